//! `--config FILE`: run a configuration saved by an earlier run. The JSON an example writes
//! records its flags, as parsed, under `"config"`. Read back, each saved value is handed to the
//! parser as the flag it was (so it passes the same checks as a typed one), ahead of the
//! command line; a flag given on the command line replaces its saved value.
//!
//! The flags struct is the parser and the saved record at once, so the two cannot drift: its
//! field names are clap's argument ids and the saved keys alike.

use clap::error::ErrorKind;
use clap::parser::ValueSource;
use clap::{ArgMatches, CommandFactory, FromArgMatches};
use serde_json::{Map, Value};
use std::collections::BTreeSet;
use std::ffi::OsString;
use std::path::Path;

/// The key the saved flags sit under in an example's JSON.
pub const CONFIG_KEY: &str = "config";

/// Flags parsed from the command line and, where asked, a saved configuration.
pub struct Parsed<C> {
    pub flags: C,
    /// Ids of the flags that were given, on the command line or in the configuration file; the
    /// rest hold their defaults.
    pub given: BTreeSet<String>,
}

/// Parses `args` (the program name first) into `C`. Where the result names a configuration
/// file (`config_of`), the flags not given on the command line take its saved values. Every
/// refusal is a clap error (usage exit status 2; `--help` and `--version` exit 0).
pub fn parse<C: CommandFactory + FromArgMatches>(
    args: impl IntoIterator<Item = OsString>,
    config_of: impl Fn(&C) -> Option<&Path>,
) -> Result<Parsed<C>, clap::Error> {
    let args: Vec<OsString> = args.into_iter().collect();
    let matches = C::command().try_get_matches_from(&args)?;
    let flags = C::from_arg_matches(&matches)?;
    let Some(path) = config_of(&flags).map(Path::to_path_buf) else {
        return Ok(Parsed {
            given: given(&matches),
            flags,
        });
    };
    let saved = read_saved(&path)?;
    let mut tokens: Vec<OsString> = args.iter().take(1).cloned().collect();
    let command = C::command();
    for (key, value) in &saved {
        if given_on_command_line(&matches, key) {
            continue;
        }
        let arg = command
            .get_arguments()
            .find(|a| a.get_id().as_str() == key.as_str())
            .and_then(|a| a.get_long())
            .ok_or_else(|| refusal::<C>(&path, &format!("\"{key}\" is no flag of this program")))?;
        let token = |v: String| OsString::from(format!("--{arg}={v}"));
        match value {
            Value::Null | Value::Bool(false) => {}
            Value::Bool(true) => tokens.push(format!("--{arg}").into()),
            Value::String(s) => tokens.push(token(s.clone())),
            Value::Number(n) => tokens.push(token(n.to_string())),
            // Lists and points are comma-separated values on the command line.
            Value::Array(items) => {
                let items: Option<Vec<String>> = items.iter().map(scalar).collect();
                let items = items
                    .ok_or_else(|| refusal::<C>(&path, &format!("\"{key}\" is not a list of values")))?;
                tokens.push(token(items.join(",")));
            }
            Value::Object(_) => return Err(refusal::<C>(&path, &format!("\"{key}\" is not a flag's value"))),
        }
    }
    tokens.extend(args.iter().skip(1).cloned());
    let matches = C::command().try_get_matches_from(tokens)?;
    let flags = C::from_arg_matches(&matches)?;
    Ok(Parsed {
        given: given(&matches),
        flags,
    })
}

/// The ids of the flags the command line (as the parser saw it) holds.
fn given(matches: &ArgMatches) -> BTreeSet<String> {
    matches
        .ids()
        .filter(|id| matches.value_source(id.as_str()) == Some(ValueSource::CommandLine))
        .map(|id| id.as_str().to_string())
        .collect()
}

fn given_on_command_line(matches: &ArgMatches, id: &str) -> bool {
    matches.ids().any(|i| i.as_str() == id) && matches.value_source(id) == Some(ValueSource::CommandLine)
}

/// A list item as the command line writes it.
fn scalar(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        _ => None,
    }
}

/// The saved flags of `path`: its `"config"` object, or the file itself when it is one.
fn read_saved(path: &Path) -> Result<Map<String, Value>, clap::Error> {
    let text = std::fs::read_to_string(path).map_err(|e| raw_refusal(path, &e.to_string()))?;
    let value: Value =
        serde_json::from_str(&text).map_err(|e| raw_refusal(path, &format!("not JSON: {e}")))?;
    match value {
        Value::Object(mut map) => match map.remove(CONFIG_KEY) {
            Some(Value::Object(config)) => Ok(config),
            Some(_) => Err(raw_refusal(path, &format!("\"{CONFIG_KEY}\" is not an object"))),
            None => Ok(map),
        },
        _ => Err(raw_refusal(path, "not a JSON object")),
    }
}

fn raw_refusal(path: &Path, problem: &str) -> clap::Error {
    clap::Error::raw(ErrorKind::Io, format!("--config {}: {problem}\n", path.display()))
}

fn refusal<C: CommandFactory>(path: &Path, problem: &str) -> clap::Error {
    C::command().error(
        ErrorKind::ValueValidation,
        format!("--config {}: {problem}", path.display()),
    )
}
