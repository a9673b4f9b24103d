//! Where a value of a JSON text is: the line and column of the value a path such as
//! `bodies[2].links[5]` names, so that an error found after parsing (an index out of range,
//! a limit passed) points into the file as a syntax error does.
//!
//! The text has already been parsed, so it is valid JSON; the walk only skips values.

/// One step of a path: a key of an object or an index of an array.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

/// The steps of `path`: `a.b[3].c` is `a`, `b`, 3, `c`.
fn steps(path: &str) -> Vec<Step<'_>> {
    let mut out = Vec::new();
    for part in path.split('.').filter(|p| !p.is_empty()) {
        let (key, rest) = part.split_once('[').map_or((part, ""), |(k, r)| (k, r));
        if !key.is_empty() {
            out.push(Step::Key(key));
        }
        for index in rest.split('[') {
            if let Ok(n) = index.trim_end_matches(']').parse() {
                out.push(Step::Index(n));
            }
        }
    }
    out
}

fn skip_space(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && b[i].is_ascii_whitespace() {
        i += 1;
    }
    i
}

/// The index just past the string that starts at `i` (at its opening quote).
fn skip_string(b: &[u8], mut i: usize) -> usize {
    i += 1;
    while i < b.len() {
        match b[i] {
            b'\\' => i += 2,
            b'"' => return i + 1,
            _ => i += 1,
        }
    }
    i
}

/// The index just past the value that starts at `i`.
fn skip_value(b: &[u8], mut i: usize) -> usize {
    match b.get(i) {
        Some(b'"') => skip_string(b, i),
        Some(b'{' | b'[') => {
            let mut depth = 0usize;
            while i < b.len() {
                match b[i] {
                    b'"' => {
                        i = skip_string(b, i);
                        continue;
                    }
                    b'{' | b'[' => depth += 1,
                    b'}' | b']' => {
                        depth -= 1;
                        if depth == 0 {
                            return i + 1;
                        }
                    }
                    _ => {}
                }
                i += 1;
            }
            i
        }
        _ => {
            while i < b.len() && !matches!(b[i], b',' | b']' | b'}') && !b[i].is_ascii_whitespace()
            {
                i += 1;
            }
            i
        }
    }
}

/// The byte offset of the value `path` names in `text`, or of the deepest part of it that
/// exists.
fn offset(text: &str, path: &str) -> usize {
    let b = text.as_bytes();
    let mut i = skip_space(b, 0);
    for step in steps(path) {
        let found = match step {
            Step::Key(key) => find_key(b, i, key),
            Step::Index(n) => find_index(b, i, n),
        };
        match found {
            Some(at) => i = at,
            None => break,
        }
    }
    i
}

fn find_key(b: &[u8], i: usize, key: &str) -> Option<usize> {
    if b.get(i) != Some(&b'{') {
        return None;
    }
    let mut i = skip_space(b, i + 1);
    while b.get(i) == Some(&b'"') {
        let end = skip_string(b, i);
        let name = &b[i + 1..end.saturating_sub(1).max(i + 1)];
        i = skip_space(b, end);
        if b.get(i) != Some(&b':') {
            return None;
        }
        i = skip_space(b, i + 1);
        if name == key.as_bytes() {
            return Some(i);
        }
        i = skip_space(b, skip_value(b, i));
        if b.get(i) != Some(&b',') {
            return None;
        }
        i = skip_space(b, i + 1);
    }
    None
}

fn find_index(b: &[u8], i: usize, n: usize) -> Option<usize> {
    if b.get(i) != Some(&b'[') {
        return None;
    }
    let mut i = skip_space(b, i + 1);
    for _ in 0..n {
        i = skip_space(b, skip_value(b, i));
        if b.get(i) != Some(&b',') {
            return None;
        }
        i = skip_space(b, i + 1);
    }
    (b.get(i) != Some(&b']')).then_some(i)
}

/// The line and column (both from 1, columns in characters) of the value `path` names in
/// the JSON `text`, or of the deepest part of the path the text has.
pub(crate) fn line_column(text: &str, path: &str) -> (usize, usize) {
    let at = offset(text, path).min(text.len());
    // Every offset the walk stops at is at an ASCII byte or the end: a char boundary.
    let before = text.get(..at).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |k| k + 1);
    (line, before[start..].chars().count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_path_is_found_where_its_value_starts() {
        let text = "{\n  \"a\": [1, {\"b\": \"x]\"}],\n  \"bodies\": [\n    {\"rope\": {}},\n    {\"points\": {\"links\": [[0, 1], [2, 99]]}}\n  ]\n}";
        assert_eq!(line_column(text, "bodies[0]"), (4, 5));
        assert_eq!(line_column(text, "bodies[1]"), (5, 5));
        assert_eq!(line_column(text, "bodies[1].points.links[1]"), (5, 35));
        // A path the text lacks stops at the deepest part it has.
        assert_eq!(line_column(text, "bodies[7]"), (3, 13));
        assert_eq!(line_column(text, "a[1].b"), (2, 18));
    }
}
