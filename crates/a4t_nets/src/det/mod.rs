//! Detection building blocks for the hierarchical AffordanceNet (Do, Nguyen, Reid,
//! "AffordanceNet", ICRA 2018, arXiv:1709.07326, on Mask R-CNN, He et al. ICCV 2017):
//! anchors, box coding, non-maximum suppression, the RPN head, anchor matching, proposal
//! selection, the RoI heads with A4T's affordance classification and fusion, the mask head's
//! optional finer features (one FPN step from C2), training
//! targets, post-processing, and the whole network ([`AffordanceNet`]), with torchvision
//! 0.26's semantics (`torchvision/models/detection/{anchor_utils,_utils,rpn,roi_heads}.py`,
//! `torchvision/ops/boxes.py`).
//! Boxes are `(x1, y1, x2, y2)` in pixels, `x2 − x1` the width (no +1).

pub mod affordance;
pub mod anchors;
pub mod box_coder;
pub mod config;
pub mod mask_features;
pub mod matcher;
pub mod model;
pub mod nms;
pub mod postprocess;
mod roi_heads;
pub mod rpn;
pub mod targets;

pub use affordance::{
    AffordanceHeads, AffordanceHeadsConfig, AffordanceHeadsOutput, AffordanceMode, BoxHeadOutput,
    fuse_affordances,
};
pub use anchors::AnchorGenerator;
pub use box_coder::BoxCoder;
pub use config::{AffordanceNetConfig, FeatureLevel};
pub use mask_features::{MaskFeatures, MaskFpn};
pub use matcher::{Match, Matcher};
pub use model::{AffordanceNet, DetLosses, IMAGENET_MEAN, IMAGENET_STD};
pub use nms::{batched_nms, box_iou, nms};
pub use postprocess::{
    Detection, DetectionParams, DetectionScore, ScoredBox, affordance_map, detection_scores,
    paste_mask,
};
pub use rpn::{ProposalParams, Proposals, RpnHead, RpnOutput, select_proposals};
pub use targets::DetTarget;
