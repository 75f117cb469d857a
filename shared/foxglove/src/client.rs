//! A Foxglove WebSocket client that subscribes to every channel and counts what comes: the soak's
//! connected client (`hrc bench soak --foxglove`).

use futures_util::{SinkExt as _, StreamExt as _};
use std::collections::HashSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use tokio_tungstenite::tungstenite::{self, Message, client::IntoClientRequest, http::HeaderValue};

/// What the client took.
#[derive(Debug, Default)]
pub struct Taken {
    pub channels: AtomicU64,
    pub messages: AtomicU64,
    pub bytes: AtomicU64,
}

/// Connect to `url` (`ws://host:port`), subscribe to every channel advertised, and count messages
/// until the server closes (or the caller drops the future).
pub async fn watch(url: &str, taken: Arc<Taken>) -> Result<(), tungstenite::Error> {
    let mut request = url.into_client_request()?;
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static("foxglove.sdk.v1"),
    );
    let (mut ws, _) = tokio_tungstenite::connect_async(request).await?;
    let mut subscribed: HashSet<u64> = HashSet::new();
    let mut next_id: u32 = 0;
    while let Some(msg) = ws.next().await {
        match msg? {
            Message::Text(text) => {
                let Ok(v) = serde_json::from_str::<serde_json::Value>(text.as_str()) else {
                    continue;
                };
                if v["op"] != "advertise" {
                    continue;
                }
                let mut subs = vec![];
                for ch in v["channels"].as_array().into_iter().flatten() {
                    let Some(id) = ch["id"].as_u64() else {
                        continue;
                    };
                    if subscribed.insert(id) {
                        next_id += 1;
                        subs.push(serde_json::json!({"id": next_id, "channelId": id}));
                    }
                }
                if !subs.is_empty() {
                    taken
                        .channels
                        .fetch_add(subs.len() as u64, Ordering::Relaxed);
                    let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                    ws.send(Message::text(msg.to_string())).await?;
                }
            }
            Message::Binary(b) if b.first() == Some(&1) => {
                taken.messages.fetch_add(1, Ordering::Relaxed);
                taken.bytes.fetch_add(b.len() as u64, Ordering::Relaxed);
            }
            Message::Close(_) => break,
            _ => {}
        }
    }
    Ok(())
}
