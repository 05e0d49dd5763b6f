//! The importer's logger callback, its categories, and message escaping.
//!
//! Categories (declared in the model description): `logStatusError` and `logStatusWarning`
//! are on from instantiation whatever `loggingOn` says (errors are not debug output);
//! `logAll` (everything, one line per step) follows `loggingOn` and `fmi2SetDebugLogging`.
//! Messages are pre-formatted: every `%` is doubled, because importers pass the message to
//! a printf-like function as the format string.

#![forbid(unsafe_code)]

use std::ffi::{c_int, CStr, CString};

use super::instance::Status;

/// Where an instance's messages go: called with the instance name, the status, the category
/// and the escaped message. The FMI layer (`ffi.rs`) builds it around the importer's C
/// callback; it holds the only `unsafe` of logging.
pub type Sink = Box<dyn Fn(&CStr, c_int, &CStr, &CStr)>;

/// A log category of the model description.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    /// `logStatusError`: refused calls and failures.
    Error,
    /// `logStatusWarning`: warnings and discarded steps.
    Warning,
    /// `logAll`: everything, including one line per doStep.
    All,
}

impl Category {
    /// The category's name in the model description.
    pub fn name(self) -> &'static str {
        match self {
            Category::Error => "logStatusError",
            Category::Warning => "logStatusWarning",
            Category::All => "logAll",
        }
    }

    /// The category called `name`, if it is one of ours.
    pub fn from_name(name: &str) -> Option<Category> {
        [Category::Error, Category::Warning, Category::All]
            .into_iter()
            .find(|c| c.name() == name)
    }

    /// The category a message of status `s` goes to.
    pub fn of(s: Status) -> Category {
        match s {
            Status::Ok | Status::Pending => Category::All,
            Status::Warning | Status::Discard => Category::Warning,
            Status::Error | Status::Fatal => Category::Error,
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Doubles every `%` and replaces NUL bytes, so the text survives a printf-like importer.
pub fn escape(message: &str) -> CString {
    let s = message.replace('%', "%%").replace('\0', "\\0");
    CString::new(s).unwrap_or_default()
}

/// The logger of one instance.
pub struct Logger {
    sink: Option<Sink>,
    name: CString,
    enabled: [bool; 3],
}

impl std::fmt::Debug for Logger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Logger")
            .field("sink", &self.sink.is_some())
            .field("name", &self.name)
            .field("enabled", &self.enabled)
            .finish()
    }
}

impl Logger {
    /// A logger that passes its messages to `sink` (if any) under the instance's name.
    pub fn new(sink: Option<Sink>, name: &str, logging_on: bool) -> Logger {
        Logger {
            sink,
            name: escape(name),
            enabled: [true, true, logging_on],
        }
    }

    /// A logger that drops everything (for tests of the safe layer).
    pub fn silent() -> Logger {
        Logger::new(None, "", false)
    }

    /// Turns categories on or off; `categories` empty means all of them (for `on`) or only
    /// `logAll` (for off: errors and warnings are always reported unless named explicitly).
    pub fn set_categories(&mut self, on: bool, categories: &[String]) -> Result<(), String> {
        let mut cats = Vec::with_capacity(categories.len());
        for c in categories {
            match Category::from_name(c) {
                Some(cat) => cats.push(cat),
                None => {
                    return Err(format!(
                        "unknown log category \"{c}\": the categories are logStatusError, logStatusWarning and logAll"
                    ))
                }
            }
        }
        if cats.is_empty() {
            if on {
                self.enabled = [true; 3];
            } else {
                self.enabled[Category::All.index()] = false;
            }
        }
        for c in cats {
            self.enabled[c.index()] = on;
        }
        Ok(())
    }

    /// Whether a message in `category` would be passed on.
    pub fn is_enabled(&self, category: Category) -> bool {
        self.sink.is_some()
            && (self.enabled[category.index()] || self.enabled[Category::All.index()])
    }

    /// Passes `message` (escaped) to the importer if its category is enabled.
    pub fn log(&self, status: Status, category: Category, message: &str) {
        if !self.is_enabled(category) {
            return;
        }
        if let Some(sink) = &self.sink {
            sink(
                &self.name,
                status as c_int,
                &escape(category.name()),
                &escape(message),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_is_doubled_and_nul_replaced() {
        assert_eq!(escape("50% of 100%").to_str().unwrap(), "50%% of 100%%");
        assert_eq!(escape("a\0b").to_str().unwrap(), "a\\0b");
    }

    #[test]
    fn unknown_categories_are_refused_and_known_ones_toggle() {
        let mut l = Logger::silent();
        assert!(l.set_categories(true, &["logFoo".into()]).is_err());
        l.set_categories(true, &["logAll".into()]).unwrap();
        assert!(l.enabled[2]);
        l.set_categories(false, &[]).unwrap();
        assert!(!l.enabled[2] && l.enabled[0]);
        l.set_categories(false, &["logStatusError".into()]).unwrap();
        assert!(!l.enabled[0]);
    }
}
