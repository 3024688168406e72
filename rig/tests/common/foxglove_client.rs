//! A Foxglove WebSocket client (protocol `foxglove.sdk.v1`), written here
//! from the protocol's spec on `tungstenite`, to read what `deploy --live`
//! serves: the channels it advertises, and its messages decoded to JSON.
//! Shared by tests/live_stream.rs and benches/live_stream.rs.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::net::TcpStream;

use serde_json::{json, Value};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// One channel as advertised.
#[derive(Debug, Clone, PartialEq)]
pub struct Advertised {
    pub id: u64,
    pub topic: String,
    pub encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema: String,
}

/// One message received: its channel's topic, log time (ns) and body.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    pub topic: String,
    pub log_time: u64,
    pub body: Value,
}

pub struct Client {
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
    pub server_name: String,
    pub channels: Vec<Advertised>,
    /// Subscription id -> topic.
    subscribed: BTreeMap<u32, String>,
}

fn text_of(m: Message) -> Option<Value> {
    match m {
        Message::Text(t) => Some(serde_json::from_str(t.as_str()).expect("the server's text messages are JSON")),
        _ => None,
    }
}

impl Client {
    /// Connects to `url` (`ws://HOST:PORT`): the server's info, then its channels.
    pub fn connect(url: &str) -> Client {
        let mut req = url.into_client_request().unwrap();
        req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        let (mut ws, resp) = tungstenite::connect(req).expect("the live server takes a connection");
        assert_eq!(resp.headers().get("sec-websocket-protocol").unwrap(), "foxglove.sdk.v1");
        let mut server_name = String::new();
        loop {
            let Some(v) = text_of(ws.read().unwrap()) else { continue };
            match v["op"].as_str() {
                Some("serverInfo") => server_name = v["name"].as_str().unwrap_or("").to_string(),
                Some("advertise") => {
                    let channels = v["channels"].as_array().unwrap().iter().map(advertised).collect();
                    return Client { ws, server_name, channels, subscribed: BTreeMap::new() };
                }
                _ => {}
            }
        }
    }

    /// Subscribes to every channel, and returns once the server has taken
    /// the subscriptions: it answers an invalid message (sent after them)
    /// with an error status, and handles a client's messages in order.
    pub fn subscribe_all(&mut self) {
        let subs: Vec<Value> = self.channels.iter().enumerate().map(|(i, c)| json!({ "id": i as u32 + 1, "channelId": c.id })).collect();
        for (i, c) in self.channels.iter().enumerate() {
            self.subscribed.insert(i as u32 + 1, c.topic.clone());
        }
        self.ws.send(Message::text(json!({ "op": "subscribe", "subscriptions": subs }).to_string())).unwrap();
        self.ws.send(Message::text("ping: not a protocol message".to_string())).unwrap();
        loop {
            if let Some(v) = text_of(self.ws.read().unwrap()) {
                if v["op"] == "status" && v["level"] == 2 {
                    assert!(v["message"].as_str().unwrap().starts_with("Invalid message"), "{v}");
                    return;
                }
            }
        }
    }

    /// The next message on a subscribed channel (`None`: the connection closed).
    pub fn next(&mut self) -> Option<Received> {
        loop {
            match self.ws.read() {
                Ok(Message::Binary(b)) if b.first() == Some(&1) && b.len() >= 13 => {
                    let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                    let log_time = u64::from_le_bytes(b[5..13].try_into().unwrap());
                    let body = serde_json::from_slice(&b[13..]).expect("a message body is JSON");
                    return Some(Received { topic: self.subscribed[&sub].clone(), log_time, body });
                }
                Ok(Message::Close(_)) | Err(_) => return None,
                Ok(_) => {}
            }
        }
    }

    /// Closes the connection.
    pub fn close(mut self) {
        let _ = self.ws.close(None);
        while self.ws.read().is_ok() {}
    }
}

fn advertised(c: &Value) -> Advertised {
    let s = |k: &str| c[k].as_str().unwrap_or("").to_string();
    Advertised { id: c["id"].as_u64().unwrap(), topic: s("topic"), encoding: s("encoding"), schema_name: s("schemaName"), schema_encoding: s("schemaEncoding"), schema: s("schema") }
}
