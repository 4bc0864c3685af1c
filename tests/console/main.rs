//! Tests of the web console (`/ui`): its safety rules over HTTP, and its pages in a real
//! headless Chromium (Debian's `chromium` and `chromium-driver`, driven over WebDriver). The
//! browser test is ignored unless asked for with `--ignored` (docs/testing.md).

mod browser;
#[allow(dead_code)]
#[path = "../api/helpers.rs"]
mod helpers;
mod http;
mod pages;
