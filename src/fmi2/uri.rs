//! `fmuResourceLocation` of fmi2Instantiate: a URI (RFC 3986) of the FMU's resources folder.
//! Masters pass `file:///abs/path/resources` (fmpy, FMI Library), `file:/abs/path` (some older
//! tools), `file://localhost/abs/path`, with or without a trailing slash, percent-encoded.

use std::path::PathBuf;

/// The local path of a `file:` URI, or why there is none.
pub fn file_uri_to_path(uri: &str) -> Result<PathBuf, String> {
    let lower = uri.get(..5).map(|s| s.to_ascii_lowercase());
    if lower.as_deref() != Some("file:") {
        return Err(format!("'{uri}' is not a file: URI"));
    }
    let rest = &uri[5..];
    let path_part = if let Some(after) = rest.strip_prefix("//") {
        // file://authority/path: only an empty authority or localhost means this machine.
        let slash = after.find('/').unwrap_or(after.len());
        let authority = &after[..slash];
        if !(authority.is_empty() || authority.eq_ignore_ascii_case("localhost")) {
            return Err(format!("'{uri}' names the host '{authority}', not this machine"));
        }
        &after[slash..]
    } else {
        rest
    };
    // Drop a query or fragment, if any.
    let path_part = path_part.split(['?', '#']).next().unwrap_or("");
    if !path_part.starts_with('/') {
        return Err(format!("'{uri}' has no absolute path"));
    }
    let bytes = percent_decode(path_part).ok_or_else(|| format!("'{uri}' has an invalid percent escape"))?;
    let mut path = bytes_to_path(bytes);
    // "file:///x/resources/" and "file:///x/resources" are the same folder.
    if path.as_os_str().len() > 1 {
        path = path.components().collect();
    }
    Ok(path)
}

fn percent_decode(s: &str) -> Option<Vec<u8>> {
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
    Some(out)
}

#[cfg(unix)]
fn bytes_to_path(bytes: Vec<u8>) -> PathBuf {
    use std::os::unix::ffi::OsStringExt;
    PathBuf::from(std::ffi::OsString::from_vec(bytes))
}

#[cfg(not(unix))]
fn bytes_to_path(bytes: Vec<u8>) -> PathBuf {
    let s = String::from_utf8_lossy(&bytes).into_owned();
    // file:///C:/dir -> C:/dir
    let s = match s.as_bytes() {
        [b'/', d, b':', ..] if d.is_ascii_alphabetic() => s[1..].to_string(),
        _ => s,
    };
    PathBuf::from(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forms_masters_use() {
        let p = PathBuf::from("/tmp/fmu x/resources");
        for uri in [
            "file:///tmp/fmu%20x/resources",
            "file:///tmp/fmu%20x/resources/",
            "file:/tmp/fmu%20x/resources",
            "file:/tmp/fmu x/resources/",
            "file://localhost/tmp/fmu%20x/resources",
            "FILE:///tmp/fmu%20x/resources",
            "file:///tmp/fmu%20x//resources/",
        ] {
            assert_eq!(file_uri_to_path(uri).unwrap(), p, "{uri}");
        }
        assert_eq!(file_uri_to_path("file:///tmp/%25d%C3%A9").unwrap(), PathBuf::from("/tmp/%dé"));
    }

    #[test]
    fn refused() {
        for uri in ["http://x/y", "", "file:", "file://server/share/x", "file:///bad%zz", "file:relative/x", "/tmp/x"] {
            assert!(file_uri_to_path(uri).is_err(), "{uri}");
        }
    }
}
