//! The network's modules: a small GroupNorm backbone with an FPN, the RPN
//! head, and the RoI heads (part class, rotated box refinement, part
//! correlation on 7×7 features; part mask on 14×14 features).

use crate::config::NetConfig;
use burn::module::{Module, ModuleMapper, Param, ParamId};
use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use burn::tensor::{Device, Tensor};

/// 3×3 convolution → GroupNorm → ReLU.
#[derive(Module, Debug)]
pub struct ConvGn {
    conv: Conv2d,
    norm: GroupNorm,
}

impl ConvGn {
    fn new(cin: usize, cout: usize, stride: usize, groups: usize, device: &Device) -> Self {
        ConvGn {
            conv: Conv2dConfig::new([cin, cout], [3, 3])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .with_bias(false)
                .init(device),
            norm: GroupNormConfig::new(groups.min(cout), cout).init(device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        relu(self.norm.forward(self.conv.forward(x)))
    }
}

fn conv(cin: usize, cout: usize, k: usize, device: &Device) -> Conv2d {
    let p = k / 2;
    Conv2dConfig::new([cin, cout], [k, k])
        .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
        .init(device)
}

/// Four stages of two ConvGn each (the first strided by 2): strides 2, 4,
/// 8, 16; then an FPN over the last three.
#[derive(Module, Debug)]
pub struct Backbone {
    stages: Vec<Vec<ConvGn>>,
    lateral: Vec<Conv2d>,
    output: Vec<Conv2d>,
}

impl Backbone {
    fn new(c: &NetConfig, device: &Device) -> Self {
        let g = c.norm_groups;
        let mut cin = 1;
        let mut stages = Vec::new();
        for &cout in &c.backbone_channels {
            stages.push(vec![
                ConvGn::new(cin, cout, 2, g, device),
                ConvGn::new(cout, cout, 1, g, device),
            ]);
            cin = cout;
        }
        let f = c.fpn_channels;
        let lateral = c.backbone_channels[1..]
            .iter()
            .map(|&ch| conv(ch, f, 1, device))
            .collect();
        let output = (0..3).map(|_| conv(f, f, 3, device)).collect();
        Backbone {
            stages,
            lateral,
            output,
        }
    }

    /// `[B, 1, H, W]` → FPN maps at strides 4, 8, 16 (`[B, F, H/s, W/s]`);
    /// H and W must be multiples of 16.
    pub fn forward(&self, x: Tensor<4>) -> Vec<Tensor<4>> {
        self.forward_fine(x).0
    }

    /// The FPN maps and the first stage's output (stride [`FINE_STRIDE`],
    /// `[B, backbone_channels[0], H/2, W/2]`), which
    /// [`crate::config::RoiConfig::mask_fine`] feeds to the mask head.
    pub fn forward_fine(&self, x: Tensor<4>) -> (Vec<Tensor<4>>, Tensor<4>) {
        let mut feats = Vec::new();
        let mut x = x;
        for stage in &self.stages {
            for layer in stage {
                x = layer.forward(x);
            }
            feats.push(x.clone());
        }
        let mut top: Option<Tensor<4>> = None;
        let mut out = Vec::new();
        for level in (0..3).rev() {
            let lat = self.lateral[level].forward(feats[level + 1].clone());
            let merged = match top {
                None => lat,
                Some(t) => {
                    let [_, _, h, w] = lat.dims();
                    let up = interpolate(
                        t,
                        InterpolateOptions::new(InterpolateMode::Nearest).with_output_size([h, w]),
                    );
                    lat + up
                }
            };
            out.push(self.output[level].forward(merged.clone()));
            top = Some(merged);
        }
        out.reverse();
        (out, feats.swap_remove(0))
    }
}

/// Stride of the backbone's first stage.
pub const FINE_STRIDE: f64 = 2.0;

/// Shared 3×3 conv, then per-anchor objectness logits and box deltas.
#[derive(Module, Debug)]
pub struct RpnHead {
    conv: Conv2d,
    objectness: Conv2d,
    deltas: Conv2d,
}

impl RpnHead {
    fn new(c: &NetConfig, device: &Device) -> Self {
        let (f, a) = (c.fpn_channels, c.anchors.per_cell());
        RpnHead {
            conv: conv(f, f, 3, device),
            objectness: conv(f, a, 1, device),
            deltas: conv(f, 5 * a, 1, device),
        }
    }

    /// Per level: objectness `[B, A·H·W]` and deltas `[B, A·H·W, 5]`, in
    /// the anchor order of [`crate::anchors::AnchorSpec::level`].
    pub fn forward(&self, feats: &[Tensor<4>]) -> Vec<(Tensor<2>, Tensor<3>)> {
        self.objectness(feats)
            .into_iter()
            .map(|(obj, t)| {
                let [b, _, h, w] = t.dims();
                let a = obj.dims()[1] / (h * w);
                let d = self
                    .deltas
                    .forward(t)
                    .reshape([b, a, 5, h * w])
                    .swap_dims(2, 3);
                (obj, d.reshape([b, a * h * w, 5]))
            })
            .collect()
    }

    /// Per level: objectness `[B, A·H·W]` and the hidden map `[B, F, H, W]`
    /// the deltas are a 1×1 convolution of ([`RpnHead::delta_params`]).
    pub fn objectness(&self, feats: &[Tensor<4>]) -> Vec<(Tensor<2>, Tensor<4>)> {
        feats
            .iter()
            .map(|f| {
                let t = relu(self.conv.forward(f.clone()));
                let obj = self.objectness.forward(t.clone());
                let [b, a, h, w] = obj.dims();
                (obj.reshape([b, a * h * w]), t)
            })
            .collect()
    }

    /// The deltas convolution as row-major `[5A, F]` weights (output
    /// channel `5·kind + j` is delta `j` of anchor kind `kind`) and `[5A]`
    /// biases.
    pub fn delta_params(&self) -> (Vec<f32>, Vec<f32>) {
        let flat = |t: Tensor<1>| {
            t.into_data()
                .convert::<f32>()
                .try_to_vec::<f32>()
                .expect("f32 parameters")
        };
        let w = self.deltas.weight.val();
        let n: usize = w.dims().iter().product();
        let bias = self
            .deltas
            .bias
            .as_ref()
            .expect("the deltas conv has a bias");
        (flat(w.reshape([n])), flat(bias.val()))
    }
}

/// Outputs of the box head for R RoIs.
pub struct BoxOutputs {
    /// `[R, classes + 1]`, background last.
    pub class_logits: Tensor<2>,
    /// `[R, 5]` class-agnostic deltas ([`crate::config::NetConfig::roi_coder`]).
    pub deltas: Tensor<2>,
}

/// Two FC layers, then class logits and box deltas, on 7×7 RoI features.
#[derive(Module, Debug)]
pub struct BoxHead {
    fc1: Linear,
    fc2: Linear,
    cls: Linear,
    deltas: Linear,
}

impl BoxHead {
    fn new(c: &NetConfig, device: &Device) -> Self {
        let din = c.fpn_channels * c.roi.box_pool * c.roi.box_pool;
        let d = c.roi.fc_dim;
        BoxHead {
            fc1: LinearConfig::new(din, d).init(device),
            fc2: LinearConfig::new(d, d).init(device),
            cls: LinearConfig::new(d, c.num_classes + 1).init(device),
            deltas: LinearConfig::new(d, 5).init(device),
        }
    }

    pub fn forward(&self, pooled: Tensor<4>) -> BoxOutputs {
        let [r, c, p, q] = pooled.dims();
        let x = pooled.reshape([r, c * p * q]);
        let h = relu(self.fc2.forward(relu(self.fc1.forward(x))));
        BoxOutputs {
            class_logits: self.cls.forward(h.clone()),
            deltas: self.deltas.forward(h),
        }
    }
}

/// Outputs of the correlation head for R parts.
pub struct CorrOutputs {
    /// `[R, 2]`: u in the frame of the part's box, divided by its √(w·h)
    /// ([`crate::frame::to_frame`]).
    pub u: Tensor<2>,
    /// `[R, G²]`: sibling-map logits over the context square's cells
    /// ([`crate::siblings`]).
    pub sibling_logits: Tensor<2>,
    /// `[R, G², 2]`: sibling offsets from the cell centres, in cells.
    pub sibling_offsets: Tensor<3>,
}

/// The correlation head: two FC layers on the part's own 7×7 features
/// beside 7×7 features of a context square around it
/// ([`crate::detector::context_box`]), then u and the sibling map. A part
/// alone rarely shows where its siblings lie (an L's arm does not show
/// which side the other arm is on); the context square does. It runs on
/// positives in training and on the kept detections at inference, not on
/// every RoI.
#[derive(Module, Debug)]
pub struct CorrHead {
    fc1: Linear,
    fc2: Linear,
    u: Linear,
    sibling_logits: Linear,
    sibling_offsets: Linear,
}

/// Initial probability of a sibling-map cell (the bias of its logit): few
/// cells hold a sibling, so the map starts near "none" instead of paying
/// a large loss on every empty cell in the first steps (the focal-loss
/// prior of RetinaNet).
const SIBLING_PRIOR: f64 = 0.02;

impl CorrHead {
    fn new(c: &NetConfig, device: &Device) -> Self {
        let din = 2 * c.fpn_channels * c.roi.box_pool * c.roi.box_pool;
        let d = c.roi.fc_dim;
        let cells = c.roi.corr_grid * c.roi.corr_grid;
        let mut sibling_logits = LinearConfig::new(d, cells).init(device);
        let prior = -((1.0 - SIBLING_PRIOR) / SIBLING_PRIOR).ln();
        sibling_logits.bias = Some(Param::from_tensor(Tensor::full([cells], prior, device)));
        CorrHead {
            fc1: LinearConfig::new(din, d).init(device),
            fc2: LinearConfig::new(d, d).init(device),
            u: LinearConfig::new(d, 2).init(device),
            sibling_logits,
            sibling_offsets: LinearConfig::new(d, 2 * cells).init(device),
        }
    }

    /// `part` and `context`: `[R, F, P, P]` each.
    pub fn forward(&self, part: Tensor<4>, context: Tensor<4>) -> CorrOutputs {
        let [r, c, p, q] = part.dims();
        let x = Tensor::cat(
            vec![
                part.reshape([r, c * p * q]),
                context.reshape([r, c * p * q]),
            ],
            1,
        );
        let g = relu(self.fc2.forward(relu(self.fc1.forward(x))));
        let logits = self.sibling_logits.forward(g.clone());
        let cells = logits.dims()[1];
        CorrOutputs {
            u: self.u.forward(g.clone()),
            sibling_logits: logits,
            sibling_offsets: self.sibling_offsets.forward(g).reshape([r, cells, 2]),
        }
    }
}

/// ConvGn × n on 14×14, a 2× transposed conv to 28×28, one logit per cell
/// and class (the part mask in the RoI frame, read from the RoI's class).
/// With [`crate::config::RoiConfig::mask_fine`], the 28×28 map is joined
/// with the first backbone stage pooled at 28×28 by a 1×1 conv and ReLU
/// before the logits.
#[derive(Module, Debug)]
pub struct MaskHead {
    convs: Vec<ConvGn>,
    up: ConvTranspose2d,
    /// The upsamplings after the first ([`crate::config::RoiConfig::mask_up`]).
    more_ups: Vec<ConvTranspose2d>,
    fine: Option<Conv2d>,
    out: Conv2d,
}

impl MaskHead {
    fn new(c: &NetConfig, device: &Device) -> Self {
        let mut cin = c.fpn_channels;
        let d = c.roi.mask_dim;
        let convs = (0..c.roi.mask_convs)
            .map(|_| {
                let l = ConvGn::new(cin, d, 1, c.norm_groups, device);
                cin = d;
                l
            })
            .collect();
        let up = |cin| {
            ConvTranspose2dConfig::new([cin, d], [2, 2])
                .with_stride([2, 2])
                .init(device)
        };
        MaskHead {
            convs,
            up: up(cin),
            more_ups: (1..c.roi.mask_up).map(|_| up(d)).collect(),
            fine: c
                .roi
                .mask_fine
                .then(|| conv(d + c.backbone_channels[0], d, 1, device)),
            out: conv(d, c.num_classes, 1, device),
        }
    }

    /// `[R, F, P, P]` → `[R, S, S]` logits (S = P · 2^`mask_up`), RoI `r` read from the
    /// output channel of its class `classes[r]`. Per-class masks, as Mask
    /// R-CNN's: one class-agnostic map made valve rings (a ring with
    /// spokes) share their last layer with five bar-like classes, and the
    /// valves' masks came out as fragments. `fine`: the first backbone
    /// stage pooled at `[R, C0, S, S]`, which a head with `mask_fine`
    /// needs and one without ignores.
    pub fn forward(
        &self,
        pooled: Tensor<4>,
        fine: Option<Tensor<4>>,
        classes: &[usize],
    ) -> Tensor<3> {
        let mut x = pooled;
        for l in &self.convs {
            x = l.forward(x);
        }
        let mut x = relu(self.up.forward(x));
        for up in &self.more_ups {
            x = relu(up.forward(x));
        }
        if let Some(join) = &self.fine {
            let fine = fine.expect("a mask_fine head gets the fine map");
            x = relu(join.forward(Tensor::cat(vec![x, fine], 1)));
        }
        let x = self.out.forward(x);
        let [r, nc, h, w] = x.dims();
        let device = x.device();
        let mut one_hot = vec![0.0f32; r * nc];
        for (i, &c) in classes.iter().enumerate() {
            one_hot[i * nc + c] = 1.0;
        }
        let pick: Tensor<4> = Tensor::from_data(
            burn::tensor::TensorData::new(one_hot, [r, nc, 1, 1]),
            &device,
        );
        (x * pick).sum_dim(1).reshape([r, h, w])
    }
}

/// The whole network's parameters.
#[derive(Module, Debug)]
pub struct PartNet {
    pub backbone: Backbone,
    pub rpn: RpnHead,
    pub box_head: BoxHead,
    pub corr_head: CorrHead,
    pub mask_head: MaskHead,
}

impl PartNet {
    /// A fresh network, each parameter's id derived from its path in the
    /// module tree (`PathIds` says why).
    pub fn new(c: &NetConfig, device: &Device) -> Self {
        let net = PartNet {
            backbone: Backbone::new(c, device),
            rpn: RpnHead::new(c, device),
            box_head: BoxHead::new(c, device),
            corr_head: CorrHead::new(c, device),
            mask_head: MaskHead::new(c, device),
        };
        net.map(&mut PathIds::default())
    }

    /// The same network with every subnormal parameter (|w| below f32's
    /// smallest normal, 1.2e-38) set to zero: no output changes (such a
    /// weight times any activation of this net is below half an ulp of
    /// the sums it joins), but multiplies by subnormals take a microcode
    /// assist on x86. Adam with weight decay walks dead weights down
    /// through that range: 1 730 of the 802 816 weights of one model's
    /// box-head fc1 made that head 2.7× slower (65 → 175 ms on 1 500 RoIs)
    /// than on a model with fewer.
    pub fn flush_subnormals(self) -> PartNet {
        self.map(&mut FlushSubnormals)
    }
}

/// Sets each parameter's id to the FNV-1a hash of its path ("rpn.conv.bias")
/// instead of burn's random one. Why: Adam's moments are saved keyed by
/// parameter id, and a network built again for `--resume` drew new ids, so
/// every resume (every `--restart-every`) started Adam afresh and carried
/// the old moments along unused: a valve run's optimizer.bin held 16 states
/// of each of its 77 parameters, 394 MB, after 15 restarts.
#[derive(Default)]
struct PathIds {
    path: Vec<String>,
}

impl ModuleMapper for PathIds {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn map_float<const D: usize>(&mut self, mut param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let fnv = self
            .path
            .join(".")
            .bytes()
            .fold(0xcbf29ce484222325u64, |h, b| {
                (h ^ u64::from(b)).wrapping_mul(0x100000001b3)
            });
        param.id = ParamId::from(fnv);
        param
    }
}

struct FlushSubnormals;

impl ModuleMapper for FlushSubnormals {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        param.map(|t| {
            let grad = t.is_require_grad();
            let tiny = t.clone().abs().lower_elem(f32::MIN_POSITIVE);
            // A new leaf: the fill is not part of any graph.
            let t = t.mask_fill(tiny, 0.0).detach();
            if grad {
                t.require_grad()
            } else {
                t
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_of_every_head() {
        let d = Device::flex();
        let c = NetConfig::preset("tiny", 3, 4).unwrap();
        let net = PartNet::new(&c, &d);
        let feats = net.backbone.forward(Tensor::zeros([2, 1, 64, 96], &d));
        let dims: Vec<[usize; 4]> = feats.iter().map(|f| f.dims()).collect();
        assert_eq!(dims, vec![[2, 32, 16, 24], [2, 32, 8, 12], [2, 32, 4, 6]]);
        let rpn = net.rpn.forward(&feats);
        let a = c.anchors.per_cell();
        assert_eq!(rpn[1].0.dims(), [2, a * 96]);
        assert_eq!(rpn[1].1.dims(), [2, a * 96, 5]);
        let out = net.box_head.forward(Tensor::zeros([5, 32, 7, 7], &d));
        assert_eq!(out.class_logits.dims(), [5, 4]);
        assert_eq!(out.deltas.dims(), [5, 5]);
        let z = || Tensor::zeros([5, 32, 7, 7], &d);
        let corr = net.corr_head.forward(z(), z());
        assert_eq!(corr.u.dims(), [5, 2]);
        assert_eq!(corr.sibling_logits.dims(), [5, 64]);
        assert_eq!(corr.sibling_offsets.dims(), [5, 64, 2]);
        assert_eq!(
            net.mask_head
                .forward(Tensor::zeros([5, 32, 14, 14], &d), None, &[0, 1, 2, 0, 1])
                .dims(),
            [5, 28, 28]
        );
    }

    #[test]
    fn a_fine_mask_head_reads_the_first_stage() {
        let d = Device::flex();
        let mut c = NetConfig::preset("tiny", 2, 3).unwrap();
        c.roi.mask_fine = true;
        let net = PartNet::new(&c, &d);
        let (fpn, fine) = net.backbone.forward_fine(Tensor::zeros([2, 1, 64, 96], &d));
        assert_eq!(fpn.len(), 3);
        assert_eq!(fine.dims(), [2, c.backbone_channels[0], 32, 48]);
        let normal = |dims: [usize; 4]| {
            Tensor::random(dims, burn::tensor::Distribution::Normal(0.0, 1.0), &d)
        };
        let pooled = normal([4, 32, 14, 14]);
        let fine = normal([4, c.backbone_channels[0], 28, 28]);
        let masks = |f: Tensor<4>| {
            let t = net
                .mask_head
                .forward(pooled.clone(), Some(f), &[0, 1, 1, 0]);
            assert_eq!(t.dims(), [4, 28, 28]);
            t.into_data().try_to_vec::<f32>().unwrap()
        };
        assert_ne!(
            masks(fine.clone()),
            masks(fine * 0.0),
            "the fine map counts"
        );
    }

    #[test]
    fn subnormal_parameters_become_zero_and_others_stay() {
        let values = [1e-40f32, -1e-39, 1.2e-38, -3e-38, 0.5, -2.0, 0.0];
        let want = [0.0f32, 0.0, 1.2e-38, -3e-38, 0.5, -2.0, 0.0];
        for device in [Device::flex(), Device::flex().autodiff()] {
            let t = Tensor::<1>::from_floats(values, &device);
            let grad = device.is_autodiff();
            let p = Param::from_tensor(if grad { t.require_grad() } else { t });
            let out = FlushSubnormals.map_float(p);
            // A training net stays trainable (resume loads through here).
            assert_eq!(out.val().is_require_grad(), grad);
            assert_eq!(out.val().into_data().try_to_vec::<f32>().unwrap(), want);
        }
    }

    #[test]
    fn each_rois_mask_is_its_class_channel() {
        let d = Device::flex();
        let c = NetConfig::preset("tiny", 3, 4).unwrap();
        let head = MaskHead::new(&c, &d);
        let pooled: Tensor<4> = Tensor::random(
            [3, 32, 14, 14],
            burn::tensor::Distribution::Normal(0.0, 1.0),
            &d,
        );
        let rows = |classes: &[usize]| -> Vec<Vec<f32>> {
            let t = head.forward(pooled.clone(), None, classes);
            (0..3)
                .map(|i| {
                    t.clone()
                        .narrow(0, i, 1)
                        .into_data()
                        .try_to_vec::<f32>()
                        .unwrap()
                })
                .collect()
        };
        let per_class: Vec<Vec<Vec<f32>>> = (0..3).map(|k| rows(&[k; 3])).collect();
        assert_ne!(per_class[0][0], per_class[1][0], "the channels differ");
        let mixed = rows(&[2, 0, 1]);
        for (i, k) in [2, 0, 1].into_iter().enumerate() {
            assert_eq!(mixed[i], per_class[k][i]);
        }
    }
}
