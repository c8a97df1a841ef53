//! The packaged binary and its resources: the hash of the binary's bytes that enters the
//! guid (so a host that caches unpacked FMUs by guid never runs a stale binary), the file
//! the binary was loaded from, and resource-location URIs.

use std::path::{Path, PathBuf};

/// The FNV-1a hash of the packaged binary, written at packaging time (part of the guid).
pub const BINARY_HASH: &str = "binary.fnv1a";

/// 64-bit FNV-1a of `bytes` from `basis`.
fn fnv1a(basis: u64, bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(basis, |h, &b| (h ^ b as u64).wrapping_mul(0x100000001b3))
}

const FNV_BASIS: u64 = 0xcbf29ce484222325;

/// A guid (`{8-4-4-4-12}` hex) from a key naming everything the FMU's identity covers:
/// two FNV-1a hashes from different bases give its 128 bits.
pub fn guid_of_key(key: &str) -> String {
    let a = fnv1a(FNV_BASIS, key.as_bytes());
    let b = fnv1a(0x84222325cbf29ce4, key.as_bytes());
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

/// The hash of a packaged binary's bytes that enters the guid (64-bit FNV-1a).
pub fn hash_bytes(bytes: &[u8]) -> u64 {
    fnv1a(FNV_BASIS, bytes)
}

/// The file this code was loaded from (the FMU's `slosh.so`, or the executable it is
/// linked into) and the [`hash_bytes`] of its bytes; computed once per process (a loaded
/// binary does not change), from the mapping of this function in /proc/self/maps.
pub fn own_binary() -> Result<(std::path::PathBuf, u64), String> {
    static OWN: std::sync::OnceLock<Result<(std::path::PathBuf, u64), String>> =
        std::sync::OnceLock::new();
    OWN.get_or_init(|| {
        let here = own_binary as *const () as usize;
        let maps = std::fs::read_to_string("/proc/self/maps")
            .map_err(|e| format!("cannot read /proc/self/maps to find this binary: {e}"))?;
        let path = maps
            .lines()
            .find_map(|l| {
                let mut f = l.split_whitespace();
                let (lo, hi) = f.next()?.split_once('-')?;
                let (lo, hi) = (
                    usize::from_str_radix(lo, 16).ok()?,
                    usize::from_str_radix(hi, 16).ok()?,
                );
                let path = f.nth(4)?;
                (lo <= here && here < hi && path.starts_with('/')).then(|| path.to_string())
            })
            .ok_or("this binary's file is not in /proc/self/maps")?;
        let path = std::path::PathBuf::from(path);
        let bytes = std::fs::read(&path)
            .map_err(|e| format!("cannot read this binary {}: {e}", path.display()))?;
        Ok((path, hash_bytes(&bytes)))
    })
    .clone()
}

/// The text of `resources/binary.fnv1a` for a binary with this [`hash_bytes`].
pub fn binary_hash_text(hash: u64) -> String {
    format!("fnv1a-64 {hash:016x}\n")
}

/// The packaged binary's hash recorded in `resources/binary.fnv1a`.
pub fn recorded_binary_hash(dir: &Path) -> Result<u64, String> {
    let path = dir.join(BINARY_HASH);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    text.trim()
        .strip_prefix("fnv1a-64 ")
        .and_then(|h| u64::from_str_radix(h, 16).ok())
        .ok_or_else(|| format!("{} is not `fnv1a-64 <16 hex digits>`", path.display()))
}

fn percent_decode(s: &str) -> Result<String, String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = s
                .get(i + 1..i + 3)
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("bad percent-encoding in `{s}`"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| format!("`{s}` is not UTF-8 once decoded"))
}

/// The directory of a resource location: `file:///abs`, `file:/abs`, `file://localhost/abs`
/// (percent-encoded, with or without a trailing slash), or a plain absolute path.
pub fn resource_dir(uri: &str) -> Result<PathBuf, String> {
    let rest = if let Some(r) = uri.strip_prefix("file://localhost/") {
        format!("/{r}")
    } else if let Some(r) = uri.strip_prefix("file:///") {
        format!("/{r}")
    } else if let Some(r) = uri.strip_prefix("file://") {
        return Err(format!(
            "resource location `{uri}` names a remote host `{}`: only local files are supported",
            r.split('/').next().unwrap_or("")
        ));
    } else if let Some(r) = uri.strip_prefix("file:/") {
        format!("/{r}")
    } else if uri.starts_with('/') {
        uri.to_string()
    } else {
        return Err(format!(
            "resource location `{uri}` is not a file: URI (file:///path/to/resources)"
        ));
    };
    let path = PathBuf::from(percent_decode(&rest)?);
    if !path.is_dir() {
        return Err(format!(
            "resource directory {} does not exist",
            path.display()
        ));
    }
    Ok(path)
}

/// fmi2Instantiate's check of the packaging: the resource folder of `resource_location`,
/// whose `resources/binary.fnv1a` must record this very binary (else binaries/ and resources/
/// come from different FMUs, and the guid the model computes would not be the packaged one).
/// Returns the folder and the binary's hash (for the guid).
pub fn packaged_resources(resource_location: Option<&str>) -> Result<(PathBuf, u64), String> {
    let uri =
        resource_location.ok_or("fmuResourceLocation is NULL: the FMU needs its resources/")?;
    let dir = resource_dir(uri)?;
    let recorded = recorded_binary_hash(&dir)?;
    let (path, own) = own_binary()?;
    if recorded != own {
        return Err(format!(
            "the binary {} (hash {own:016x}) is not the one resources/{BINARY_HASH} was packaged with ({recorded:016x}): binaries/ and resources/ come from different FMUs",
            path.display()
        ));
    }
    Ok((dir, own))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uri_forms() {
        let d = std::env::temp_dir();
        let s = d.to_str().unwrap();
        for uri in [
            format!("file://{s}"),
            format!("file://{s}/"),
            format!("file:{s}"),
            format!("file://localhost{s}"),
            s.to_string(),
        ] {
            assert_eq!(
                resource_dir(&uri).unwrap(),
                PathBuf::from(s.trim_end_matches('/')).join(""),
                "{uri}"
            );
        }
        assert!(resource_dir("http://x/y").is_err());
        assert!(resource_dir("file://otherhost/tmp").is_err());
        let sp = d.join("sl osh%");
        std::fs::create_dir_all(&sp).unwrap();
        let enc = format!("file://{}/sl%20osh%25", s.trim_end_matches('/'));
        assert_eq!(resource_dir(&enc).unwrap(), sp);
    }
}
