//! The training pass of the hierarchical AffordanceNet in each ablation mode (paper Table I):
//! the expected set of losses, gradients reaching the backbone and each head, images without
//! objects, and bad inputs rejected with errors that name the tensor.

mod det_common;

use a4t_core::ImageSize;
use a4t_nets::checkpoint::{Checkpoint, LoadInfo, LoadMode, save_checkpoint};
use a4t_nets::default_device;
use a4t_nets::det::{
    AffordanceMode, AffordanceNet, AffordanceNetConfig, DetTarget, MaskFeatures, ScoredBox,
};
use a4t_nets::model::Network;
use tch::{Device, Tensor, nn};

/// Whether some variable under `prefix` received a non-zero gradient.
fn has_grad(vs: &nn::VarStore, prefix: &str) -> bool {
    vs.variables().iter().any(|(name, t)| {
        let g = t.grad();
        name.starts_with(prefix)
            && g.defined()
            && g.abs().sum(tch::Kind::Float).double_value(&[]) > 0.0
    })
}

/// The target's boxes as the second stage's input (score 1, the true class).
fn true_boxes(target: &DetTarget) -> Vec<ScoredBox> {
    target
        .boxes
        .iter()
        .zip(&target.classes)
        .map(|(b, &c)| ScoredBox {
            box_xyxy: *b,
            score: 1.0,
            class_id: c,
        })
        .collect()
}

/// `from`'s variables saved as a checkpoint of `config`, then loaded into `into` by `mode`.
fn reload(
    from: &nn::VarStore,
    config: &AffordanceNetConfig,
    into: &nn::VarStore,
    mode: LoadMode,
) -> LoadInfo {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("net.safetensors");
    save_checkpoint(from, config, &[], &path).unwrap();
    Checkpoint::read(&path)
        .unwrap()
        .load_into(into, mode)
        .unwrap()
}

#[test]
fn test_no_affc_losses_and_gradients() {
    check_mode(AffordanceMode::NoAffC);
}

#[test]
fn test_affc_loss_losses_and_gradients() {
    check_mode(AffordanceMode::AffCLoss);
}

#[test]
fn test_affc_fusion_losses_and_gradients() {
    check_mode(AffordanceMode::AffCFusion);
}

/// One training pass in `mode` on an image with objects and one without: the expected
/// losses, all finite, `total` their sum, and gradients in the backbone and every head.
fn check_mode(mode: AffordanceMode) {
    // One intra-op thread: much steadier on a shared 2-core machine (see det_overfit.rs).
    tch::set_num_threads(1);
    let device = default_device();
    let scenes = det_common::two_scenes();
    // One image with objects and one without: the empty one must train too.
    let images = Tensor::stack(
        &[
            scenes[0].0.shallow_clone(),
            Tensor::full([3, 96, 128], 0.4, (tch::Kind::Float, Device::Cpu)),
        ],
        0,
    );
    let targets = [scenes[0].1.clone(), DetTarget::empty(det_common::SIZE)];
    tch::manual_seed(1);
    let vs = nn::VarStore::new(device);
    let config = AffordanceNetConfig::tiny().with_mode(mode);
    let net = AffordanceNet::new(vs.root(), &config).unwrap();
    let losses = net.forward_train(&images, &targets).unwrap();
    let names: Vec<&str> = losses.scalars().iter().map(|s| s.0).collect();
    let mut want = vec!["rpn_objectness", "rpn_box", "classifier", "box_reg"];
    if mode != AffordanceMode::NoAffC {
        want.push("affordance_class");
    }
    want.push("mask");
    assert_eq!(names, want, "{mode:?}");
    assert_eq!(
        losses.affordance_class.is_some(),
        mode != AffordanceMode::NoAffC
    );
    for (name, v) in losses.scalars() {
        assert!(v.is_finite() && v >= 0.0, "{mode:?} {name} = {v}");
    }
    // Ground-truth boxes are appended to the proposals, so there are positives and
    // the mask loss starts near ln 4 (4 channels, uniform logits).
    let mask = losses.mask.double_value(&[]);
    assert!(mask > 0.5, "{mode:?} mask loss {mask}");
    let total = losses.total();
    let sum: f64 = losses.scalars().iter().map(|s| s.1).sum();
    assert!((total.double_value(&[]) - sum).abs() < 1e-4 * sum.max(1.0));
    total.backward();
    for prefix in [
        "backbone.",
        "rpn.",
        "roi_heads.box_head.",
        "roi_heads.mask.",
    ] {
        assert!(
            has_grad(&vs, prefix),
            "{mode:?}: no gradient under {prefix}"
        );
    }
    let has_branch = vs
        .variables()
        .keys()
        .any(|k| k.starts_with("roi_heads.affordance."));
    assert_eq!(has_branch, mode != AffordanceMode::NoAffC);
    if has_branch {
        assert!(
            has_grad(&vs, "roi_heads.affordance."),
            "{mode:?}: AFF-C gets no gradient"
        );
    }
}

/// The mask head on C3 merged with C2 (`mask_features = "fpn_c2"`): the same losses, the
/// merge's variables get gradients, and a checkpoint trained without the merge warm-starts
/// it (every old tensor used, only `mask_fpn.*` new) with nearly the same masks, since the
/// merge starts as the upsampled C3.
#[test]
fn test_fpn_c2_mask_features_train_and_warm_start() {
    tch::set_num_threads(1);
    let device = default_device();
    let scenes = det_common::two_scenes();
    let images = Tensor::stack(&[scenes[0].0.shallow_clone()], 0);
    let targets = [scenes[0].1.clone()];
    let mut config = AffordanceNetConfig::tiny();
    config.mask_features = MaskFeatures::FpnC2;
    tch::manual_seed(3);
    let vs = nn::VarStore::new(device);
    let net = AffordanceNet::new(vs.root(), &config).unwrap();
    let losses = net.forward_train(&images, &targets).unwrap();
    let mask = losses.mask.double_value(&[]);
    assert!(mask.is_finite() && mask > 0.5, "mask loss {mask}");
    losses.total().backward();
    for prefix in ["mask_fpn.lateral.", "mask_fpn.smooth.", "roi_heads.mask."] {
        assert!(has_grad(&vs, prefix), "no gradient under {prefix}");
    }

    // Warm start: a plain network's weights into a fresh merged one.
    tch::manual_seed(4);
    let plain_vs = nn::VarStore::new(device);
    let plain = AffordanceNet::new(plain_vs.root(), &AffordanceNetConfig::tiny()).unwrap();
    let fresh_vs = nn::VarStore::new(device);
    let fresh = AffordanceNet::new(fresh_vs.root(), &config).unwrap();
    let info = reload(&plain_vs, plain.config(), &fresh_vs, LoadMode::WarmStart);
    assert!(info.unused.is_empty(), "{:?}", info.unused);
    assert_eq!(
        info.missing,
        [
            "mask_fpn.lateral.bias",
            "mask_fpn.lateral.weight",
            "mask_fpn.smooth.bias",
            "mask_fpn.smooth.weight"
        ]
    );
    let image = scenes[0].0.to_device(device);
    let boxes = true_boxes(&targets[0]);
    let a = plain.detect_in_boxes(&image, &boxes).unwrap();
    let b = fresh.detect_in_boxes(&image, &boxes).unwrap();
    assert_eq!(a.len(), b.len());
    for (da, db) in a.iter().zip(&b) {
        assert_eq!(da.affordance_scores, db.affordance_scores);
        // Affordance ids inside the box: the same on nearly every pixel (the bilinear
        // resampling moves a few argmax ties).
        let [x1, y1, x2, y2] = da.box_xyxy.map(|v| v as usize);
        let (mut same, mut all) = (0usize, 0usize);
        for y in y1..y2 {
            for x in x1..x2 {
                all += 1;
                same += usize::from(da.mask.get(y, x) == db.mask.get(y, x));
            }
        }
        let agreement = same as f64 / all as f64;
        eprintln!("warm-started masks agree on {agreement:.4} of {all} box pixels");
        assert!(agreement > 0.9, "masks agree on {agreement}");
    }
}

/// A checkpoint widened into an AffordanceNet with a wider backbone (`LoadMode::Widen`, as
/// `a4t train --init` does for one): every tensor used, and the same function, the training
/// losses of every head and the second stage's outputs, as the narrow network's.
#[test]
fn test_widened_backbone_keeps_the_function() {
    tch::set_num_threads(1);
    let device = default_device();
    let scenes = det_common::two_scenes();
    let images = Tensor::stack(&[scenes[0].0.shallow_clone()], 0);
    let targets = [scenes[0].1.clone()];
    let mut narrow = AffordanceNetConfig::tiny();
    narrow.mask_features = MaskFeatures::FpnC2;
    narrow.heads.mode = AffordanceMode::AffCFusion;
    let mut wide = narrow.clone();
    wide.backbone.width = narrow.backbone.width * 3 / 2;
    wide.heads.in_channels = narrow.heads.in_channels * 3 / 2;
    let (narrow_net, wide_net) = (
        Network::Affordance(Box::new(narrow.clone())),
        Network::Affordance(Box::new(wide.clone())),
    );
    assert!(wide_net.widens(&narrow_net) && !narrow_net.widens(&wide_net));
    let mut other = wide.clone();
    other.heads.mask_channels += 1;
    assert!(!Network::Affordance(Box::new(other)).widens(&narrow_net));

    tch::manual_seed(5);
    let vs = nn::VarStore::new(device);
    let net = AffordanceNet::new(vs.root(), &narrow).unwrap();
    tch::manual_seed(6);
    let wide_vs = nn::VarStore::new(device);
    let widened = AffordanceNet::new(wide_vs.root(), &wide).unwrap();
    let info = reload(&vs, net.config(), &wide_vs, LoadMode::Widen);
    assert!(
        info.missing.is_empty() && info.unused.is_empty(),
        "{info:?}"
    );
    for name in [
        "backbone.conv1.weight",
        "rpn.conv.0.0.weight",
        "mask_fpn.smooth.weight",
    ] {
        assert!(
            info.widened.iter().any(|n| n == name),
            "{name} not widened: {info:?}"
        );
    }

    // Training losses: the same samples (the same seed before each pass), the same values.
    let losses = |net: &AffordanceNet| {
        tch::manual_seed(7);
        net.forward_train(&images, &targets).unwrap().scalars()
    };
    for ((name, a), (_, b)) in losses(&net).into_iter().zip(losses(&widened)) {
        assert!(
            (a - b).abs() <= 1e-4 * a.abs().max(1.0),
            "{name}: {a} vs {b}"
        );
    }
    // The second stage on the true boxes: the same affordance scores and masks.
    let boxes = true_boxes(&targets[0]);
    let image = scenes[0].0.to_device(device);
    let a = net.detect_in_boxes(&image, &boxes).unwrap();
    let b = widened.detect_in_boxes(&image, &boxes).unwrap();
    assert_eq!(a.len(), b.len());
    for (da, db) in a.iter().zip(&b) {
        for (x, y) in da
            .affordance_scores
            .iter()
            .flatten()
            .zip(db.affordance_scores.iter().flatten())
        {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
        let differ = da
            .mask
            .as_slice()
            .iter()
            .zip(db.mask.as_slice())
            .filter(|(p, q)| p != q)
            .count();
        assert!(
            differ <= da.mask.as_slice().len() / 1000,
            "{differ} mask pixels differ"
        );
    }
}

#[test]
fn test_batch_without_objects_trains() {
    tch::manual_seed(2);
    let vs = nn::VarStore::new(default_device());
    let net = AffordanceNet::new(vs.root(), &AffordanceNetConfig::tiny()).unwrap();
    let images = Tensor::rand([2, 3, 64, 80], (tch::Kind::Float, Device::Cpu));
    let size = ImageSize::new(80, 64);
    let losses = net
        .forward_train(&images, &[DetTarget::empty(size), DetTarget::empty(size)])
        .unwrap();
    assert_eq!(losses.mask.double_value(&[]), 0.0);
    assert_eq!(losses.box_reg.double_value(&[]), 0.0);
    assert_eq!(losses.rpn_box.double_value(&[]), 0.0);
    assert!(losses.rpn_objectness.double_value(&[]) > 0.0);
    assert!(losses.classifier.double_value(&[]) > 0.0);
    let total = losses.total();
    assert!(total.requires_grad());
    total.backward();
    assert!(has_grad(&vs, "rpn.cls_logits"));
}

#[test]
fn test_bad_inputs_name_the_tensor() {
    let vs = nn::VarStore::new(default_device());
    let net = AffordanceNet::new(vs.root(), &AffordanceNetConfig::tiny()).unwrap();
    let size = ImageSize::new(48, 32);
    let empty = DetTarget::empty(size);
    let opts = (tch::Kind::Float, Device::Cpu);
    let err = |r: a4t_nets::Result<()>| format!("{}", r.expect_err("an error"));
    // Four channels, rank 3, two images with one target, a target of another size.
    let e = err(net
        .forward_train(
            &Tensor::rand([1, 4, 32, 48], opts),
            std::slice::from_ref(&empty),
        )
        .map(|_| ()));
    assert!(e.contains("image") && e.contains("[N, 3, H, W]"), "{e}");
    let e = err(net
        .forward_train(
            &Tensor::rand([3, 32, 48], opts),
            std::slice::from_ref(&empty),
        )
        .map(|_| ()));
    assert!(e.contains("image"), "{e}");
    let e = err(net
        .forward_train(
            &Tensor::rand([2, 3, 32, 48], opts),
            std::slice::from_ref(&empty),
        )
        .map(|_| ()));
    assert!(e.contains("targets") && e.contains("[2]"), "{e}");
    let e = err(net
        .forward_train(
            &Tensor::rand([1, 3, 32, 40], opts),
            std::slice::from_ref(&empty),
        )
        .map(|_| ()));
    assert!(
        e.contains("targets[0]") && e.contains("instance_map"),
        "{e}"
    );
    let e = err(net.detect(&Tensor::rand([2, 3, 32, 48], opts)).map(|_| ()));
    assert!(e.contains("image") && e.contains("[1, 3, H, W]"), "{e}");
    let e = err(net.detect(&Tensor::rand([1, 32, 48], opts)).map(|_| ()));
    assert!(e.contains("image"), "{e}");
    // An untrained network still detects without error, at most max_detections.
    let dets = net.detect(&Tensor::rand([3, 32, 48], opts)).unwrap();
    assert!(dets.len() <= net.config().max_detections);
    for d in &dets {
        assert_eq!(d.mask.size(), size);
    }
}
