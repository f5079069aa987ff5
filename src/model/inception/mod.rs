//! A GoogLeNet-style Inception trunk (Szegedy et al. 2015): the image encoder of the
//! retrieval embedding and of DeformNet.

mod block;
mod conv;
mod trunk;

pub use block::{BranchWidths, InceptionBlock, InceptionBlockConfig};
pub use conv::{ConvBnRelu, ConvBnReluConfig};
pub use trunk::{InceptionTrunk, InceptionTrunkConfig};
