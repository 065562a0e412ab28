//! What the sweep measures on: one view per built-in scene (its camera) and one per camera of
//! each corpus scene, each with the set and family it is reported under.

use layered_ao::camera::Camera;
use layered_ao::scene::builtin::{builtin, BUILTIN_NAMES};
use layered_ao::scene::corpus::{self, Corpus, Member};
use layered_ao::scene::Scene;

/// Family of the built-in scenes in the reports (the corpus's families are its own).
pub const BUILTIN_FAMILY: &str = "builtin";

/// A scene seen by one camera: what a row of the results is measured on.
pub struct View {
    /// `cornell`, or a corpus scene and its camera: `clutter-dense-s3/overview`.
    pub name: String,
    /// `builtin`, `tuning` or `held-out`: the set the view is reported in.
    pub set: &'static str,
    /// `builtin` or the corpus family (`clutter`, `thin`, ...).
    pub family: &'static str,
    pub scene: Scene,
    pub camera: Camera,
    /// The AO radius R, world units.
    pub radius: f32,
}

/// The set a member is reported in: built-in scenes apart from the corpus's tuning scenes
/// (they count as tuning scenes for choosing parameters, but are reported on their own).
fn set_of(member: &Member) -> &'static str {
    match member {
        Member::Builtin(_) => "builtin",
        Member::Generated(spec) => spec.split().name(),
    }
}

/// Scene names of `corpus` (built-in names and corpus scene names, without cameras).
pub fn names(corpus: Corpus) -> Vec<&'static str> {
    corpus.members().iter().map(Member::name).collect()
}

/// Every view of `corpus`, restricted to the scenes named in `only` where given (names as
/// [`names`] lists them). Builds the corpus scenes it keeps (milliseconds each).
pub fn views(corpus: Corpus, only: Option<&[String]>) -> Result<Vec<View>, String> {
    let mut views = Vec::new();
    for member in corpus.members() {
        if only.is_some_and(|names| !names.iter().any(|n| n == member.name())) {
            continue;
        }
        let set = set_of(&member);
        match member {
            Member::Builtin(name) => {
                let b = builtin(name).ok_or_else(|| format!("no built-in scene {name}"))?;
                views.push(View {
                    name: name.to_string(),
                    set,
                    family: BUILTIN_FAMILY,
                    scene: b.scene,
                    camera: b.camera,
                    radius: b.radius,
                });
            }
            Member::Generated(spec) => {
                let built = spec.build();
                for cam in &built.cameras {
                    views.push(View {
                        name: format!("{}/{}", built.name, cam.name),
                        set,
                        family: spec.family.name(),
                        scene: built.scene.clone(),
                        camera: cam.camera,
                        radius: built.radius_world,
                    });
                }
            }
        }
    }
    Ok(views)
}

/// A name usable in a file name (`/` of corpus views becomes `_`).
pub fn file_stem(name: &str) -> String {
    name.replace('/', "_")
}

/// The built-in names, for help texts.
pub fn builtin_list() -> String {
    BUILTIN_NAMES.join(", ")
}

/// Whether `name` is a scene of any set.
pub fn is_known(name: &str) -> bool {
    BUILTIN_NAMES.contains(&name) || corpus::spec(name).is_some()
}
