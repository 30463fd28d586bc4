//! The HTTP/1.1 that `partseg serve` speaks, on a plain `TcpStream`: one
//! request per connection (answers say `Connection: close`), a body of
//! `Content-Length` bytes, `Expect: 100-continue` honoured, and one
//! deadline for the whole request, so that a client that stops sending is
//! answered 408 instead of holding a thread. httparse parses the head.

use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, TcpStream};
use std::time::{Duration, Instant};

/// The most bytes of a request head (request line and headers).
const MAX_HEAD: usize = 64 << 10;

/// A request's line and headers, and the body bytes that came with them.
#[derive(Debug)]
pub struct Head {
    pub method: String,
    /// The request target: the path and the query.
    pub target: String,
    /// The body's announced length (0 without a `Content-Length`).
    pub length: usize,
    expects_continue: bool,
    start: Vec<u8>,
}

/// Why a request could not be read: an answer to give, or none because
/// the client hung up.
#[derive(Debug, PartialEq)]
pub enum Failed {
    Answer(u16, String),
    Gone,
}

/// Reads the head of a request from `stream` before `deadline`.
pub fn read_head(stream: &mut TcpStream, deadline: Instant) -> Result<Head, Failed> {
    let mut buf = Vec::with_capacity(4096);
    let mut chunk = [0u8; 4096];
    loop {
        let n = read_some(stream, &mut chunk, deadline)?;
        buf.extend_from_slice(&chunk[..n]);
        let mut headers = [httparse::EMPTY_HEADER; 64];
        let mut req = httparse::Request::new(&mut headers);
        match req.parse(&buf) {
            Ok(httparse::Status::Complete(end)) => return head_of(&req, buf[end..].to_vec()),
            Ok(httparse::Status::Partial) if buf.len() <= MAX_HEAD => {}
            Ok(httparse::Status::Partial) => {
                return Err(answer(431, "request head over 64 KiB"));
            }
            Err(e) => return Err(answer(400, format!("malformed request: {e}"))),
        }
    }
}

/// Reads the body `head` announces before `deadline` (telling a client
/// that waits for it to go on first).
pub fn read_body(stream: &mut TcpStream, head: Head, deadline: Instant) -> Result<Vec<u8>, Failed> {
    if head.expects_continue {
        stream
            .write_all(b"HTTP/1.1 100 Continue\r\n\r\n")
            .map_err(|_| Failed::Gone)?;
    }
    let mut body = head.start;
    body.truncate(head.length);
    body.reserve_exact(head.length - body.len());
    let mut chunk = vec![0u8; 64 << 10];
    while body.len() < head.length {
        let want = chunk.len().min(head.length - body.len());
        let n = read_some(stream, &mut chunk[..want], deadline)?;
        body.extend_from_slice(&chunk[..n]);
    }
    Ok(body)
}

/// Writes a JSON answer and closes the connection. `unread`: the client
/// may still be sending a body that was refused unread; it is drained for
/// up to a second first, since closing a socket with unread data resets
/// the connection and the client could lose the answer.
pub fn respond(mut stream: TcpStream, status: u16, json: &str, unread: bool) {
    let text = format!(
        "HTTP/1.1 {status} {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\
         Connection: close\r\n\r\n{json}",
        reason(status),
        json.len()
    );
    // A client that hung up or stopped reading has no answer to take.
    let _ = stream.set_write_timeout(Some(Duration::from_secs(10)));
    if stream.write_all(text.as_bytes()).is_err() || stream.shutdown(Shutdown::Write).is_err() {
        return;
    }
    if unread {
        let deadline = Instant::now() + Duration::from_secs(1);
        let mut sink = vec![0u8; 64 << 10];
        while read_some(&mut stream, &mut sink, deadline).is_ok() {}
    }
}

fn answer(status: u16, msg: impl Into<String>) -> Failed {
    Failed::Answer(status, msg.into())
}

/// At least one byte before `deadline`.
fn read_some(stream: &mut TcpStream, buf: &mut [u8], deadline: Instant) -> Result<usize, Failed> {
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(answer(408, "request not received in time (--timeout)"));
        }
        stream
            .set_read_timeout(Some(left))
            .map_err(|_| Failed::Gone)?;
        match stream.read(buf) {
            Ok(0) => return Err(Failed::Gone),
            Ok(n) => return Ok(n),
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            // The timeout: the loop's check answers it.
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => return Err(Failed::Gone),
        }
    }
}

fn head_of(req: &httparse::Request, start: Vec<u8>) -> Result<Head, Failed> {
    let mut head = Head {
        method: req.method.unwrap_or_default().to_string(),
        target: req.path.unwrap_or_default().to_string(),
        length: 0,
        expects_continue: false,
        start,
    };
    for h in req.headers.iter() {
        let value = String::from_utf8_lossy(h.value);
        let value = value.trim();
        if h.name.eq_ignore_ascii_case("content-length") {
            head.length = value
                .parse()
                .map_err(|_| answer(400, format!("Content-Length '{value}' is not a number")))?;
        } else if h.name.eq_ignore_ascii_case("transfer-encoding") {
            return Err(answer(
                411,
                "send the body with a Content-Length (chunked bodies are not read)",
            ));
        } else if h.name.eq_ignore_ascii_case("expect") {
            head.expects_continue = value.eq_ignore_ascii_case("100-continue");
        }
    }
    Ok(head)
}

fn reason(status: u16) -> &'static str {
    match status {
        100 => "Continue",
        200 => "OK",
        400 => "Bad Request",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        411 => "Length Required",
        413 => "Content Too Large",
        431 => "Request Header Fields Too Large",
        503 => "Service Unavailable",
        _ => "Internal Server Error",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::TcpListener;

    /// The server's end of a connection the client wrote `sent` to (and
    /// keeps open).
    fn received(sent: &[u8]) -> (TcpStream, TcpStream) {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let mut client = TcpStream::connect(listener.local_addr().unwrap()).unwrap();
        client.write_all(sent).unwrap();
        (listener.accept().unwrap().0, client)
    }

    fn soon() -> Instant {
        Instant::now() + Duration::from_secs(5)
    }

    #[test]
    fn a_request_in_pieces_is_read_whole() {
        let (mut s, mut client) =
            received(b"POST /segment?objects=valve HTTP/1.1\r\nHost: x\r\nContent-Length: 7\r\n");
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            client.write_all(b"\r\nabc").unwrap();
            std::thread::sleep(Duration::from_millis(50));
            client.write_all(b"defg").unwrap();
            std::thread::sleep(Duration::from_secs(1));
        });
        let head = read_head(&mut s, soon()).unwrap();
        assert_eq!(
            (head.method.as_str(), head.target.as_str()),
            ("POST", "/segment?objects=valve")
        );
        assert_eq!(head.length, 7);
        assert_eq!(read_body(&mut s, head, soon()).unwrap(), b"abcdefg");
    }

    #[test]
    fn a_client_that_stops_sending_is_timed_out() {
        let (mut s, _client) = received(b"POST /segment HTTP/1.1\r\nContent-Length: 100\r\n\r\nab");
        let head = read_head(&mut s, soon()).unwrap();
        let t = Instant::now();
        let got = read_body(&mut s, head, Instant::now() + Duration::from_millis(300));
        assert!(matches!(got, Err(Failed::Answer(408, _))), "{got:?}");
        assert!(t.elapsed() < Duration::from_secs(2));
        let (mut s, _client) = received(b"GET /hea");
        let got = read_head(&mut s, Instant::now() + Duration::from_millis(300));
        assert!(matches!(got, Err(Failed::Answer(408, _))));
    }

    #[test]
    fn a_client_that_waits_for_100_continue_gets_it() {
        let (mut s, mut client) = received(
            b"POST /segment HTTP/1.1\r\nContent-Length: 3\r\nExpect: 100-continue\r\n\r\n",
        );
        let reader = std::thread::spawn(move || {
            let mut got = [0u8; 25];
            client.read_exact(&mut got).unwrap();
            client.write_all(b"xyz").unwrap();
            got
        });
        let head = read_head(&mut s, soon()).unwrap();
        assert_eq!(read_body(&mut s, head, soon()).unwrap(), b"xyz");
        assert_eq!(&reader.join().unwrap(), b"HTTP/1.1 100 Continue\r\n\r\n");
    }

    #[test]
    fn bad_heads_get_their_status() {
        for (sent, status) in [
            (&b"NOT HTTP\r\n\r\n"[..], 400),
            (b"POST / HTTP/1.1\r\nContent-Length: lots\r\n\r\n", 400),
            (
                b"POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n",
                411,
            ),
        ] {
            let (mut s, _client) = received(sent);
            let got = read_head(&mut s, soon());
            assert!(
                matches!(got, Err(Failed::Answer(st, _)) if st == status),
                "{got:?}"
            );
        }
        let (mut s, mut client) = received(b"GET / HTTP/1.1\r\n");
        std::thread::spawn(move || {
            let filler = format!("X-Filler: {}\r\n", "a".repeat(2000));
            for _ in 0..40 {
                if client.write_all(filler.as_bytes()).is_err() {
                    break;
                }
            }
            std::thread::sleep(Duration::from_secs(1));
        });
        assert!(matches!(
            read_head(&mut s, soon()),
            Err(Failed::Answer(431, _))
        ));
        let (mut s, client) = received(b"GET /he");
        drop(client);
        assert_eq!(read_head(&mut s, soon()).err(), Some(Failed::Gone));
    }

    #[test]
    fn an_answer_is_a_complete_response() {
        let (s, mut client) = received(b"");
        respond(s, 413, r#"{"error":"big"}"#, true);
        let mut got = String::new();
        client.read_to_string(&mut got).unwrap();
        assert_eq!(
            got,
            "HTTP/1.1 413 Content Too Large\r\nContent-Type: application/json\r\n\
             Content-Length: 15\r\nConnection: close\r\n\r\n{\"error\":\"big\"}"
        );
    }
}
