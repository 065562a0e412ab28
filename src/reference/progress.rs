//! Progress of a reference computation, told to the caller: the library draws nothing itself
//! (a tool draws a bar from these calls; an engine or a test passes [`Silent`]).

/// Told how a computation proceeds: [`RowProgress::started`] once, [`RowProgress::row_done`]
/// once per finished image row (from the worker threads, in any order), [`RowProgress::finished`]
/// at the end.
pub trait RowProgress: Sync {
    /// `label` names what is computed; `rows` is how many rows there are.
    fn started(&self, label: &str, rows: u32) {
        let _ = (label, rows);
    }

    fn row_done(&self) {}

    fn finished(&self) {}
}

/// Reports nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

impl RowProgress for Silent {}
