//! The console's static files, embedded in the binary: one stylesheet, one small script (no
//! library), the icon. URLs carry a content digest so browsers may cache them for long.

use std::sync::OnceLock;

use axum::extract::Path;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};

use super::{UiError, BASE};

/// (name, media type, contents).
const FILES: [(&str, &str, &str); 3] = [
    (
        "console.css",
        "text/css; charset=utf-8",
        include_str!("assets/console.css"),
    ),
    (
        "console.js",
        "text/javascript; charset=utf-8",
        include_str!("assets/console.js"),
    ),
    (
        "favicon.svg",
        "image/svg+xml",
        include_str!("assets/favicon.svg"),
    ),
];

fn digest(name: &str) -> &'static str {
    static DIGESTS: OnceLock<Vec<String>> = OnceLock::new();
    let all = DIGESTS.get_or_init(|| {
        FILES
            .iter()
            .map(|(_, _, body)| hex::encode(&Sha256::digest(body.as_bytes())[..6]))
            .collect()
    });
    FILES
        .iter()
        .position(|(n, _, _)| *n == name)
        .map(|i| all[i].as_str())
        .unwrap_or("")
}

/// The URL of an embedded file, with its digest.
pub fn url(name: &str) -> String {
    format!("{BASE}/assets/{name}?v={}", digest(name))
}

pub async fn serve(Path(file): Path<String>) -> Result<Response, UiError> {
    let Some((_, media_type, body)) = FILES.iter().find(|(n, _, _)| *n == file) else {
        return Err(UiError::NotFound(format!("no console file `{file}`")));
    };
    let mut response = body.into_response();
    let h = response.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(media_type));
    h.insert(
        header::CACHE_CONTROL,
        HeaderValue::from_static("public, max-age=86400"),
    );
    Ok(response)
}
