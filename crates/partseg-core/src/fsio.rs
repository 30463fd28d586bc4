//! File I/O that never leaves a half-written output and whose errors name the
//! file: every writer goes through a temporary file in the target folder that
//! is renamed over the target only once complete.

use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically (temp file + rename), creating parent folders.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create folder", dir.display()))?;
    let mut tmp = tempfile::NamedTempFile::new_in(dir)
        .with_context(|| format!("{}: cannot create a temporary file", dir.display()))?;
    tmp.write_all(bytes)
        .with_context(|| format!("{}: write failed", path.display()))?;
    // Temporary files are created owner-only; outputs are ordinary files.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644))
            .with_context(|| format!("{}: cannot set permissions", path.display()))?;
    }
    tmp.persist(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot write: {}", path.display(), e.error))?;
    Ok(())
}

/// Serialises `value` as JSON into `path` atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let bytes = serde_json::to_vec(value)
        .with_context(|| format!("{}: cannot serialise", path.display()))?;
    write_atomic(path, &bytes)
}

/// Reads and parses a JSON file; the error names the file and the position.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    serde_json::from_slice(&bytes)
        .map_err(|e| anyhow::anyhow!("{}: invalid JSON: {e}", path.display()))
}

/// Encodes an image as PNG and writes it atomically.
pub fn write_png<P, C>(path: &Path, img: &image::ImageBuffer<P, C>) -> Result<()>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let mut buf = std::io::Cursor::new(Vec::new());
    img.write_to(&mut buf, image::ImageFormat::Png)
        .with_context(|| format!("{}: cannot encode PNG", path.display()))?;
    write_atomic(path, buf.get_ref())
}

/// Loads any supported image as 8-bit grayscale; corrupt or empty files are an
/// error naming the file.
pub fn load_gray(path: &Path) -> Result<image::GrayImage> {
    let img = image::open(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot decode image: {e}", path.display()))?;
    nonempty_gray(img).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// [`load_gray`] for an image file held in memory (its format read from
/// its first bytes).
pub fn decode_gray(bytes: &[u8]) -> Result<image::GrayImage> {
    let img =
        image::load_from_memory(bytes).map_err(|e| anyhow::anyhow!("cannot decode image: {e}"))?;
    nonempty_gray(img)
}

fn nonempty_gray(img: image::DynamicImage) -> Result<image::GrayImage> {
    if img.width() == 0 || img.height() == 0 {
        anyhow::bail!("image is empty (0 pixels)");
    }
    Ok(img.into_luma8())
}

/// The image files (by extension) directly inside `dir`, sorted by name so
/// that every machine reads them in the same order.
pub fn image_files(dir: &Path) -> Result<Vec<std::path::PathBuf>> {
    const EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "bmp", "tif", "tiff"];
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot read folder", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        })
        .collect();
    paths.sort();
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_leaves_no_temp_files_and_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/a.json");
        write_json(&p, &vec![1, 2, 3]).unwrap();
        let v: Vec<i32> = read_json(&p).unwrap();
        assert_eq!(v, [1, 2, 3]);
        assert_eq!(std::fs::read_dir(p.parent().unwrap()).unwrap().count(), 1);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&p).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o644);
        }
        std::fs::write(&p, b"[1, 2").unwrap();
        let e = read_json::<Vec<i32>>(&p).unwrap_err().to_string();
        assert!(e.contains("a.json") && e.contains("invalid JSON"), "{e}");
        std::fs::write(dir.path().join("bad.png"), b"not a png").unwrap();
        let e = load_gray(&dir.path().join("bad.png"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.png"), "{e}");
    }

    #[test]
    fn image_files_are_the_folders_images_by_name() {
        let dir = tempfile::tempdir().unwrap();
        for f in ["b.PNG", "a.jpg", "c.txt", "d.tiff"] {
            std::fs::write(dir.path().join(f), b"").unwrap();
        }
        std::fs::create_dir(dir.path().join("e.png")).unwrap();
        let names: Vec<String> = image_files(dir.path())
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["a.jpg", "b.PNG", "d.tiff"]);
        let e = image_files(&dir.path().join("missing"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing: cannot read folder"), "{e}");
    }
}
