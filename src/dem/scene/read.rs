//! Reading scene and data files: only regular files, never more than a size limit, and never
//! waiting. A FIFO would block the open (and so fmi2ExitInitializationMode) until a writer
//! appears, and a character device such as /dev/zero never ends; both are refused before
//! anything is read, as is a file larger than its limit or than the memory the process can still
//! allocate.

use std::io::Read;
use std::path::Path;

/// Largest scene TOML file read (64 MiB).
pub const MAX_SCENE_FILE_BYTES: u64 = 64 << 20;

/// Largest `write_data` file read (4 GiB: about 10^7 spheres with velocities).
pub const MAX_DATA_FILE_BYTES: u64 = 4 << 30;

/// What a non-regular file is, in words.
fn kind(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

fn check(meta: &std::fs::Metadata, limit: u64, what: &str) -> Result<(), String> {
    if !meta.is_file() {
        return Err(format!("is {}, not a regular file: a {what} must be a regular file", kind(meta)));
    }
    if meta.len() > limit {
        return Err(format!("is {} bytes, more than the {limit} bytes a {what} may have", meta.len()));
    }
    Ok(())
}

/// The bytes of the regular file at `path`, at most `limit` of them; `what` names the kind of
/// file in messages ("scene file", "data file"). The error is the reason only (the caller names
/// the path).
pub fn read_regular(path: &Path, limit: u64, what: &str) -> Result<Vec<u8>, String> {
    // stat first: it does not open, so it neither blocks on a FIFO nor touches a device.
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read: {e}"))?;
    check(&meta, limit, what)?;
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // Should the path have been replaced by a FIFO since the stat, the open returns at once.
        options.custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY);
    }
    let file = options.open(path).map_err(|e| format!("cannot read: {e}"))?;
    // The file opened is the one checked, whatever happened to the path in between.
    let meta = file.metadata().map_err(|e| format!("cannot read: {e}"))?;
    check(&meta, limit, what)?;
    if let Some(avail) = crate::dem::memory::available_bytes() {
        if meta.len() > avail {
            return Err(format!("is {} bytes, more than the {avail} bytes this process can still allocate", meta.len()));
        }
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // One byte more than the limit tells a file that grew while being read.
    file.take(limit + 1).read_to_end(&mut bytes).map_err(|e| format!("cannot read: {e}"))?;
    if bytes.len() as u64 > limit {
        return Err(format!("grew beyond the {limit} bytes a {what} may have while it was read"));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_directories_are_refused_without_reading() {
        let e = read_regular(Path::new("/dev/zero"), MAX_SCENE_FILE_BYTES, "scene file").unwrap_err();
        assert!(e.contains("a character device, not a regular file"), "{e}");
        let e = read_regular(Path::new("/"), MAX_SCENE_FILE_BYTES, "scene file").unwrap_err();
        assert!(e.contains("a directory"), "{e}");
        let e = read_regular(Path::new("/no/such/file"), MAX_SCENE_FILE_BYTES, "scene file").unwrap_err();
        assert!(e.contains("cannot read"), "{e}");
    }

    #[test]
    fn the_size_limit_is_checked_before_reading() {
        let dir = tempfile_dir("limit");
        let p = dir.join("big.toml");
        std::fs::write(&p, b"0123456789").unwrap();
        assert_eq!(read_regular(&p, 10, "scene file").unwrap(), b"0123456789");
        let e = read_regular(&p, 9, "scene file").unwrap_err();
        assert!(e.contains("is 10 bytes, more than the 9 bytes a scene file may have"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn tempfile_dir(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("dsm_read_{tag}_{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
