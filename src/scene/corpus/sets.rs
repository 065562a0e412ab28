//! The scene sets the benchmark offers: the built-in scenes, the corpus's tuning and held-out
//! scenes, and all of them.

use std::fmt;

use super::table::SCENES;
use super::{SceneSpec, Split};
use crate::scene::builtin::BUILTIN_NAMES;

/// A set of scenes the benchmark can be asked to run on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Corpus {
    /// The built-in scenes ([`BUILTIN_NAMES`]).
    Builtin,
    /// The corpus's tuning scenes.
    Tuning,
    /// The corpus's held-out scenes.
    HeldOut,
    /// The built-in scenes, then every corpus scene.
    All,
}

/// A scene set name that [`Corpus::parse`] does not know.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownCorpus(pub String);

impl fmt::Display for UnknownCorpus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = Corpus::ALL.iter().map(|c| c.name()).collect();
        write!(
            f,
            "unknown scene set `{}` (expected one of: {})",
            self.0,
            names.join(", ")
        )
    }
}

impl std::error::Error for UnknownCorpus {}

impl Corpus {
    pub const ALL: [Corpus; 4] = [Corpus::Builtin, Corpus::Tuning, Corpus::HeldOut, Corpus::All];

    /// `builtin`, `tuning`, `held-out` or `all`: the spelling of the command line.
    pub fn name(self) -> &'static str {
        match self {
            Corpus::Builtin => "builtin",
            Corpus::Tuning => "tuning",
            Corpus::HeldOut => "held-out",
            Corpus::All => "all",
        }
    }

    /// The set called `name` (as [`Corpus::name`] spells it).
    pub fn parse(name: &str) -> Result<Corpus, UnknownCorpus> {
        Corpus::ALL
            .into_iter()
            .find(|c| c.name() == name)
            .ok_or_else(|| UnknownCorpus(name.to_string()))
    }

    /// The scenes of the set, in a fixed order, without building any.
    pub fn members(self) -> Vec<Member> {
        let builtins = BUILTIN_NAMES.iter().map(|&n| Member::Builtin(n));
        let generated = |split: Option<Split>| {
            SCENES
                .iter()
                .filter(move |s| split.is_none_or(|want| s.split() == want))
                .map(Member::Generated)
        };
        match self {
            Corpus::Builtin => builtins.collect(),
            Corpus::Tuning => generated(Some(Split::Tuning)).collect(),
            Corpus::HeldOut => generated(Some(Split::HeldOut)).collect(),
            Corpus::All => builtins.chain(generated(None)).collect(),
        }
    }
}

impl fmt::Display for Corpus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One scene of a [`Corpus`] set: a built-in scene (build it with
/// [`crate::scene::builtin::builtin`]) or a generated one (build it with [`SceneSpec::build`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Member {
    Builtin(&'static str),
    Generated(&'static SceneSpec),
}

impl Member {
    pub fn name(&self) -> &'static str {
        match self {
            Member::Builtin(name) => name,
            Member::Generated(spec) => spec.name,
        }
    }

    /// A built-in scene is a tuning scene: the crate's parameters were chosen on them.
    pub fn split(&self) -> Split {
        match self {
            Member::Builtin(_) => Split::Tuning,
            Member::Generated(spec) => spec.split(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_partition_the_corpus() {
        let count = |c: Corpus| c.members().len();
        assert_eq!(count(Corpus::Builtin), BUILTIN_NAMES.len());
        assert_eq!(count(Corpus::Tuning) + count(Corpus::HeldOut), SCENES.len());
        assert_eq!(count(Corpus::All), BUILTIN_NAMES.len() + SCENES.len());
        assert!(Corpus::HeldOut
            .members()
            .iter()
            .all(|m| m.split() == Split::HeldOut));
        assert!(Corpus::Builtin
            .members()
            .iter()
            .all(|m| m.split() == Split::Tuning));
    }
}
