//! Small formatting helpers shared by the pages: numbers, times (as `<time>` elements the script
//! shows in the browser's locale), class features with units, URL query strings.

use std::collections::BTreeMap;

use maud::{html, Markup};
use skillgraph_graph::manifest::ClassValue;
use skillgraph_graph::schema::Feature;

/// A number with `digits` decimals, without a trailing `-0`.
pub fn num(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return x.to_string();
    }
    let s = format!("{x:.digits$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// A number as short as it can be without losing what matters for display (≤ 4 significant
/// decimals).
pub fn short(x: f64) -> String {
    if x == x.trunc() && x.abs() < 1e9 {
        return format!("{x:.0}");
    }
    let s = format!("{x:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A timestamp the server stores (RFC 3339, UTC) as a `<time>` element: UTC text without
/// script, the browser's locale with it.
pub fn time(ts: &str) -> Markup {
    let text = ts
        .split_once('.')
        .map(|(head, _)| head)
        .unwrap_or(ts.trim_end_matches('Z'))
        .replace('T', " ");
    html! { time datetime=(ts) { (text) " UTC" } }
}

pub fn optional_time(ts: Option<&str>) -> Markup {
    match ts {
        Some(t) => time(t),
        None => html! { span.muted { "—" } },
    }
}

/// Bytes as KiB / MiB.
pub fn bytes(n: usize) -> String {
    let n = n as f64;
    if n >= 1024.0 * 1024.0 {
        format!("{:.1} MiB", n / (1024.0 * 1024.0))
    } else if n >= 1024.0 {
        format!("{:.1} KiB", n / 1024.0)
    } else {
        format!("{n:.0} B")
    }
}

/// One class feature value with its unit: `0.35–0.45 m`, `fixed`, `3 m`.
pub fn class_value(value: &ClassValue, unit: Option<&str>) -> String {
    let unit = unit.map(|u| format!(" {u}")).unwrap_or_default();
    match value {
        ClassValue::Number(x) => format!("{}{unit}", short(*x)),
        ClassValue::Range([lo, hi]) => format!("{}–{}{unit}", short(*lo), short(*hi)),
        ClassValue::Label(l) => l.clone(),
    }
}

/// A class's features in schema order: `d_ref 0.35–0.45 m · r_perc 1.5–2.5 m`.
pub fn class_features(features: &[Feature], values: &BTreeMap<String, ClassValue>) -> Markup {
    html! {
        @for (i, f) in features.iter().filter(|f| values.contains_key(&f.name)).enumerate() {
            @if i > 0 { " · " }
            span.feature { span.feature-name { (f.name) } " " (class_value(&values[&f.name], f.unit.as_deref())) }
        }
    }
}

/// Feature values of a point (a job's target) in schema order with units.
pub fn point_features(features: &[Feature], values: &[f64]) -> Markup {
    html! {
        @for (i, (f, v)) in features.iter().zip(values).enumerate() {
            @if i > 0 { " · " }
            @let label = f.categories.as_ref().and_then(|c| c.iter().find(|(_, code)| **code == *v).map(|(l, _)| l.clone()));
            span.feature {
                span.feature-name { (f.name) } " "
                @match label {
                    Some(l) => (l),
                    None => { (short(*v)) @if let Some(u) = &f.unit { " " (u) } },
                }
            }
        }
    }
}

/// Percent-encodes a query-string value.
pub fn url_encode(s: &str) -> String {
    form_urlencoded::byte_serialize(s.as_bytes()).collect()
}

/// A query string from key/value pairs, skipping empty values.
pub fn query_string(pairs: &[(&str, String)]) -> String {
    let mut ser = form_urlencoded::Serializer::new(String::new());
    for (k, v) in pairs.iter().filter(|(_, v)| !v.is_empty()) {
        ser.append_pair(k, v);
    }
    ser.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short_and_never_negative_zero() {
        assert_eq!(num(-0.0001, 2), "0.00");
        assert_eq!(num(0.956, 2), "0.96");
        assert_eq!(short(3.0), "3");
        assert_eq!(short(0.35), "0.35");
        assert_eq!(short(1.0 / 3.0), "0.3333");
    }

    #[test]
    fn times_keep_the_stored_value_for_the_browser_and_show_utc() {
        let t = time("2026-12-15T12:00:01.123Z").into_string();
        assert!(t.contains(r#"datetime="2026-12-15T12:00:01.123Z""#));
        assert!(t.contains("2026-12-15 12:00:01 UTC"));
    }

    #[test]
    fn class_values_carry_their_unit() {
        assert_eq!(
            class_value(&ClassValue::Range([0.35, 0.45]), Some("m")),
            "0.35–0.45 m"
        );
        assert_eq!(
            class_value(&ClassValue::Label("fixed".into()), None),
            "fixed"
        );
    }

    #[test]
    fn query_strings_skip_empty_values_and_encode() {
        assert_eq!(
            query_string(&[("family", "a b&c".into()), ("task", String::new())]),
            "family=a+b%26c"
        );
    }
}
