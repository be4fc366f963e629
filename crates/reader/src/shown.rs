//! Names read from files, as messages show them: bounded, so that a 10 kB marker name or a
//! recording with thousands of markers gives a readable one-line error, not a 10 kB one.

use std::borrow::Cow;

/// Longest name shown whole, in characters.
pub const MAX_NAME_CHARS: usize = 48;
/// Most names a list shows before "and N more".
pub const MAX_LISTED: usize = 24;

/// `s`, or its start with its length when longer than [`MAX_NAME_CHARS`].
///
/// ```
/// use armcomfort_reader::shown;
/// assert_eq!(shown::name("RSHO"), "RSHO");
/// let long = "x".repeat(10_000);
/// let s = shown::name(&long);
/// assert!(s.len() < 80 && s.ends_with("(10000 bytes)"));
/// ```
pub fn name(s: &str) -> Cow<'_, str> {
    match s.char_indices().nth(MAX_NAME_CHARS) {
        None => Cow::Borrowed(s),
        Some(_) => {
            let head: String = s.chars().take(MAX_NAME_CHARS - 8).collect();
            Cow::Owned(format!("{head}… ({} bytes)", s.len()))
        }
    }
}

/// The names, each through [`name`], joined by `sep`; past [`MAX_LISTED`], "and N more".
///
/// ```
/// use armcomfort_reader::shown;
/// assert_eq!(shown::list(&["a", "b"], ", "), "a, b");
/// let many: Vec<String> = (0..100).map(|i| format!("M{i}")).collect();
/// assert!(shown::list(&many, ", ").ends_with("M23, and 76 more"));
/// ```
pub fn list<S: AsRef<str>>(names: &[S], sep: &str) -> String {
    let mut out = String::new();
    for (k, n) in names.iter().take(MAX_LISTED).enumerate() {
        if k > 0 {
            out.push_str(sep);
        }
        out.push_str(&name(n.as_ref()));
    }
    if names.len() > MAX_LISTED {
        out.push_str(&format!(", and {} more", names.len() - MAX_LISTED));
    }
    out
}
