//! A loopback (127.0.0.1) chat-completions server for tests: it answers rewrites by echoing
//! the sentence and judges with the first listed part, and injects failures by plan.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// What the server does on one attempt of one payload.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Act {
    Ok,
    TooMany(u32),
    ServerError,
    Hang(Duration),
    Truncated,
    BreakMode,
}

pub type Plan = dyn Fn(&serde_json::Value, u32) -> Act + Send + Sync;

#[derive(Default)]
pub struct Log {
    pub requests: u64,
    pub per_payload: HashMap<String, u32>,
    pub auth: Vec<String>,
}

pub struct Server {
    pub url: String,
    pub log: Arc<Mutex<Log>>,
}

/// Starts the server; `plan(payload, attempt)` (attempt from 0) picks the behaviour.
pub fn start(plan: Arc<Plan>) -> Server {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/v1", l.local_addr().unwrap());
    let log = Arc::new(Mutex::new(Log::default()));
    let log2 = log.clone();
    std::thread::spawn(move || {
        for s in l.incoming().flatten() {
            let (plan, log) = (plan.clone(), log2.clone());
            std::thread::spawn(move || {
                let _ = serve(s, &*plan, &log);
            });
        }
    });
    Server { url, log }
}

fn serve(s: TcpStream, plan: &Plan, log: &Mutex<Log>) -> std::io::Result<()> {
    let mut r = BufReader::new(s.try_clone()?);
    let mut w = s;
    loop {
        let mut line = String::new();
        if r.read_line(&mut line)? == 0 {
            return Ok(());
        }
        let (mut len, mut auth) = (0usize, String::new());
        loop {
            let mut h = String::new();
            r.read_line(&mut h)?;
            let h = h.trim_end();
            if h.is_empty() {
                break;
            }
            let lower = h.to_ascii_lowercase();
            if let Some(v) = lower.strip_prefix("content-length:") {
                len = v.trim().parse().unwrap_or(0);
            }
            if lower.starts_with("authorization:") {
                auth = h["authorization:".len()..].trim().to_string();
            }
        }
        let mut body = vec![0u8; len];
        r.read_exact(&mut body)?;
        let payload: serde_json::Value = serde_json::from_slice(&body).unwrap_or_default();
        let key = payload.to_string();
        let attempt = {
            let mut g = log.lock().unwrap();
            g.requests += 1;
            g.auth.push(auth);
            let n = g.per_payload.entry(key).or_insert(0);
            *n += 1;
            *n - 1
        };
        let sys = payload["messages"][0]["content"]
            .as_str()
            .unwrap_or("")
            .to_string();
        let user = payload["messages"][1]["content"]
            .as_str()
            .unwrap_or("")
            .to_string();
        let answer = if sys.contains("has these parts: ") {
            let list = sys.split("has these parts: ").nth(1).unwrap_or("");
            list.split([',', '.'])
                .next()
                .unwrap_or("")
                .trim()
                .to_string()
        } else {
            user.clone()
        };
        let ok_body = |content: &str| {
            serde_json::json!({
                "id": "x", "object": "chat.completion",
                "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}],
                "usage": {"prompt_tokens": 40, "completion_tokens": 12, "total_tokens": 52}
            })
            .to_string()
        };
        let (status, extra, body) = match plan(&payload, attempt) {
            Act::Ok => ("200 OK", String::new(), ok_body(&answer)),
            Act::TooMany(s) => (
                "429 Too Many Requests",
                format!("Retry-After: {s}\r\n"),
                "{}".into(),
            ),
            Act::ServerError => ("500 Internal Server Error", String::new(), "oops".into()),
            Act::Hang(d) => {
                std::thread::sleep(d);
                ("200 OK", String::new(), ok_body(&answer))
            }
            Act::Truncated => {
                let b = ok_body(&answer);
                ("200 OK", String::new(), b[..b.len() / 2].to_string())
            }
            Act::BreakMode => (
                "200 OK",
                String::new(),
                ok_body(&format!(
                    "{answer} The mug, the chair and the knife by the handle and the seat"
                )),
            ),
        };
        let resp = format!(
            "HTTP/1.1 {status}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n{extra}\r\n{body}",
            body.len()
        );
        if w.write_all(resp.as_bytes()).is_err() {
            return Ok(());
        }
    }
}
