//! Resource locations (URIs) and the scenes packaged in `resources/`:
//! `resources/scene.toml` (the packaged scene, the default of parameter `scene`) and
//! `resources/scenes/<name>.toml` (the bundled scenes). Resources are only read.

use slosh::scene::Scene;
use std::path::{Path, PathBuf};

pub const PACKAGED_SCENE: &str = "scene.toml";
pub const SCENES_DIR: &str = "scenes";
/// The FNV-1a hash of the packaged binary, written at packaging time (part of the guid).
pub const BINARY_HASH: &str = "binary.fnv1a";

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

/// The packaged scene's text (for the guid) and the scene.
pub fn packaged_scene(dir: &Path) -> Result<(String, Scene), String> {
    let path = dir.join(PACKAGED_SCENE);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let scene = Scene::from_file(&path).map_err(|e| e.to_string())?;
    Ok((text, scene))
}

/// The text of `resources/binary.fnv1a` for a binary with this [`super::hash_bytes`].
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

/// A scene by name: the packaged scene's own name, or `resources/scenes/<name>.toml`.
pub fn scene_by_name(dir: &Path, packaged: &Scene, name: &str) -> Result<Scene, String> {
    if name == packaged.name {
        return Ok(packaged.clone());
    }
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(format!("scene name `{name}`: use letters, digits, _ or -"));
    }
    let path = dir.join(SCENES_DIR).join(format!("{name}.toml"));
    if !path.is_file() {
        let mut have: Vec<String> = std::fs::read_dir(dir.join(SCENES_DIR))
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .filter_map(|e| {
                        e.file_name()
                            .to_str()
                            .and_then(|n| n.strip_suffix(".toml"))
                            .map(String::from)
                    })
                    .collect()
            })
            .unwrap_or_default();
        have.sort();
        return Err(format!(
            "no scene `{name}` in this FMU (packaged: {}; bundled: {})",
            packaged.name,
            have.join(", ")
        ));
    }
    Scene::from_file(&path).map_err(|e| e.to_string())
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
