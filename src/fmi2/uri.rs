//! Decoding of `fmuResourceLocation`: a `file:` URI (RFC 8089) to a local path.

#![forbid(unsafe_code)]

/// The local path of a `file:` URI: `file:///a%20b/res`, `file://localhost/a/res` and
/// `file:/a/res` all give `/a b/res` (without a trailing slash). Anything else is refused.
pub fn file_uri_to_path(uri: &str) -> Result<String, String> {
    let rest = uri
        .strip_prefix("file://")
        .map(|r| r.strip_prefix("localhost").unwrap_or(r))
        .or_else(|| uri.strip_prefix("file:"))
        .ok_or_else(|| format!("resource location \"{uri}\" is not a file: URI"))?;
    if !rest.starts_with('/') {
        return Err(format!(
            "resource location \"{uri}\" names a remote host or is not absolute"
        ));
    }
    let decoded = percent_decode(rest)
        .ok_or_else(|| format!("resource location \"{uri}\" has a bad %-escape"))?;
    let trimmed = decoded.trim_end_matches('/');
    Ok(if trimmed.is_empty() {
        "/".into()
    } else {
        trimmed.into()
    })
}

fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = s.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_uris_decode() {
        for (uri, path) in [
            ("file:///tmp/my%20fmu/resources/", "/tmp/my fmu/resources"),
            ("file:///tmp/a b/resources", "/tmp/a b/resources"),
            ("file://localhost/x/y", "/x/y"),
            ("file:/x/%7Ey", "/x/~y"),
            ("file:///", "/"),
        ] {
            assert_eq!(file_uri_to_path(uri).as_deref(), Ok(path), "{uri}");
        }
        for bad in [
            "http://x/y",
            "file://server/share",
            "file:///a%2",
            "file:///a%zz",
            "/plain/path",
        ] {
            assert!(file_uri_to_path(bad).is_err(), "{bad}");
        }
    }
}
