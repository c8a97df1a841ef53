//! Resource locations (URIs) and the scenes packaged in `resources/`:
//! `resources/scene.toml` (the packaged scene, the default of parameter `scene`) and
//! `resources/scenes/<name>.toml` (the bundled scenes). Resources are only read.

use slosh::scene::Scene;
use std::path::Path;

pub const PACKAGED_SCENE: &str = "scene.toml";
pub const SCENES_DIR: &str = "scenes";
pub use slosh_fmi2::binary::{binary_hash_text, BINARY_HASH};

/// The packaged scene's text (for the guid) and the scene.
pub fn packaged_scene(dir: &Path) -> Result<(String, Scene), String> {
    let path = dir.join(PACKAGED_SCENE);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let scene = Scene::from_file(&path).map_err(|e| e.to_string())?;
    Ok((text, scene))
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
