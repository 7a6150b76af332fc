//! Image inputs of nodes: `sensor_msgs/Image` on `topic`, or `sensor_msgs/CompressedImage`
//! (JPEG or PNG) on `topic/compressed` as image_transport's compressed plugin names it. Nodes
//! that take images expose the choice as a parameter of type [`ImageTransport`].

use navid_msgs::image::{ImageError, PixelBuffer};
use navid_msgs::sensor_msgs::{CompressedImage, Image};
use navid_msgs::std_msgs::Header;
use ros2_client::{QosProfile, Subscription};
use serde::{Deserialize, Serialize};

use crate::node::{RosNode, TopicError};

/// How an image topic is transported.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum ImageTransport {
    /// `sensor_msgs/Image` on the topic itself.
    #[default]
    Raw,
    /// `sensor_msgs/CompressedImage` (JPEG or PNG) on `<topic>/compressed`.
    Compressed,
}

impl ImageTransport {
    /// The topic that carries `base` in this transport.
    pub fn topic(self, base: &str) -> String {
        match self {
            Self::Raw => base.to_string(),
            Self::Compressed => format!("{}/compressed", base.trim_end_matches('/')),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ImageInputError {
    #[error("undecodable sample on {topic}: {reason}")]
    Sample { topic: String, reason: String },
    #[error("bad image on {topic}: {source}")]
    Image { topic: String, source: ImageError },
}

/// An image with its header, unpacked to a tightly packed buffer.
#[derive(Debug, Clone)]
pub struct ReceivedImage {
    pub header: Header,
    pub pixels: PixelBuffer,
}

enum Source {
    Raw(Subscription<Image>),
    Compressed(Subscription<CompressedImage>),
}

/// A subscription to an image topic in either transport.
pub struct ImageInput {
    source: Source,
    topic: String,
}

impl ImageInput {
    pub fn subscribe<P>(
        node: &mut RosNode<P>,
        base_topic: &str,
        transport: ImageTransport,
        qos: &QosProfile,
    ) -> Result<Self, TopicError> {
        let topic = node.resolve(&transport.topic(base_topic))?;
        let source = match transport {
            ImageTransport::Raw => Source::Raw(node.subscription::<Image>(&topic, qos)?),
            ImageTransport::Compressed => Source::Compressed(node.subscription::<CompressedImage>(&topic, qos)?),
        };
        Ok(ImageInput { source, topic })
    }

    /// The resolved topic this input reads.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The next image. A malformed one is an error for that sample only; keep reading.
    pub async fn next(&self) -> Result<ReceivedImage, ImageInputError> {
        let sample_err = |e: String| ImageInputError::Sample { topic: self.topic.clone(), reason: e };
        let image_err = |source| ImageInputError::Image { topic: self.topic.clone(), source };
        match &self.source {
            Source::Raw(sub) => {
                let (image, _) = sub.async_take().await.map_err(|e| sample_err(e.to_string()))?;
                let pixels = image.to_pixel_buffer().map_err(image_err)?;
                Ok(ReceivedImage { header: image.header, pixels })
            }
            Source::Compressed(sub) => {
                let (image, _) = sub.async_take().await.map_err(|e| sample_err(e.to_string()))?;
                let pixels = image.decode().map_err(image_err)?;
                Ok(ReceivedImage { header: image.header, pixels })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compressed_transport_uses_the_image_transport_topic_name() {
        assert_eq!(ImageTransport::Raw.topic("/camera/image_raw"), "/camera/image_raw");
        assert_eq!(ImageTransport::Compressed.topic("/camera/image_raw"), "/camera/image_raw/compressed");
        let parsed: ImageTransport = serde_yaml::from_str("compressed").unwrap();
        assert_eq!(parsed, ImageTransport::Compressed);
    }
}
