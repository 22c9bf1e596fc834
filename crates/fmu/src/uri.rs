//! `fmi2Instantiate` passes the resources folder as a URI (`file:///tmp/x/resources`,
//! `file://localhost/…`, `file:/…`, percent-encoded); FMI 3 passes a plain path.

use std::path::PathBuf;

use crate::Error;

/// Converts the `fmuResourceLocation` argument to a path. A plain absolute path is accepted
/// too (some importers pass one). Percent escapes (`%20`) are decoded.
pub fn resource_path_from_uri(uri: &str) -> Result<PathBuf, Error> {
    let bad = |why: &str| Error::ResourceUri {
        uri: uri.to_owned(),
        why: why.to_owned(),
    };
    let rest = if let Some(r) = uri.strip_prefix("file://") {
        // authority: empty or localhost
        if let Some(r) = r.strip_prefix("localhost") {
            r
        } else if r.starts_with('/') {
            r
        } else {
            return Err(bad(
                "only local file URIs (file:///path or file://localhost/path)",
            ));
        }
    } else if let Some(r) = uri.strip_prefix("file:") {
        r
    } else if uri.starts_with('/') {
        uri
    } else {
        return Err(bad("expected a file: URI or an absolute path"));
    };
    if !rest.starts_with('/') {
        return Err(bad("the path must be absolute"));
    }
    let decoded = percent_decode(rest).ok_or_else(|| bad("invalid percent escape"))?;
    Ok(PathBuf::from(decoded))
}

fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b.get(i + 1..i + 3)?;
            let hex = std::str::from_utf8(hex).ok()?;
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
    fn forms_of_file_uri() {
        let p = PathBuf::from("/tmp/a b/resources");
        assert_eq!(
            resource_path_from_uri("file:///tmp/a%20b/resources").unwrap(),
            p
        );
        assert_eq!(
            resource_path_from_uri("file://localhost/tmp/a%20b/resources").unwrap(),
            p
        );
        assert_eq!(
            resource_path_from_uri("file:/tmp/a%20b/resources").unwrap(),
            p
        );
        assert_eq!(resource_path_from_uri("/tmp/a b/resources").unwrap(), p);
        assert_eq!(
            resource_path_from_uri("file:///tmp/r%C3%A9s/").unwrap(),
            PathBuf::from("/tmp/rés/")
        );
    }

    #[test]
    fn rejects_bad_uris() {
        for u in [
            "http://x/y",
            "file://otherhost/x",
            "relative/path",
            "file:///bad%zz",
            "file:///cut%2",
        ] {
            assert!(resource_path_from_uri(u).is_err(), "{u} should be rejected");
        }
    }
}
