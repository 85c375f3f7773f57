//! What every node does with topics: announce a type with its definition, frame and unframe
//! payloads (TCPROS sends each message after its 4-byte length), publish without failing.

use crate::node::NodeError;
use foresee_ros::defs::full_text;
use roslibrust::ros1::{NodeHandle, PublisherAny};

/// The node error of a failed step.
pub(crate) fn ros_error(what: impl Into<String>, e: impl std::fmt::Display) -> NodeError {
    NodeError::Ros { what: what.into(), reason: e.to_string() }
}

/// Advertises `topic` of type `ty` (announced with its full definition), `queue` messages deep.
pub(crate) async fn advertise(nh: &NodeHandle, topic: &str, ty: &str, queue: usize) -> Result<PublisherAny, NodeError> {
    let def = full_text(ty).map_err(|e| ros_error(format!("advertising {topic}"), e))?;
    nh.advertise_any(topic, ty, &def, queue, false)
        .await
        .map_err(|e| ros_error(format!("advertising {topic} ({ty})"), e))
}

/// A payload with the 4-byte length TCPROS frames it with (what `PublisherAny` sends).
pub(crate) fn framed(payload: Vec<u8>) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + 4);
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

/// The payload of a received message (without its 4-byte length).
pub(crate) fn body(bytes: &[u8]) -> &[u8] {
    bytes.get(4..).unwrap_or(&[])
}

/// Publishes `payload`; a failure is logged (a node keeps running without that subscriber).
pub(crate) async fn publish(p: &PublisherAny, payload: Vec<u8>) {
    if let Err(e) = p.publish(framed(payload)).await {
        log::warn!("publishing: {e}");
    }
}
