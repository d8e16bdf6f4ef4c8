//! Finding the key and line behind a byte offset or a dotted key, for error messages.

use toml::de::{DeTable, DeValue};

/// 1-based line of a byte offset.
pub(super) fn line_of_offset(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// The dotted key of the innermost entry whose key or value contains `offset`.
pub(super) fn key_at(text: &str, offset: usize) -> Option<String> {
    let doc = DeTable::parse(text).ok()?;
    let mut path = Vec::new();
    find(doc.get_ref(), offset, &mut path).then(|| path.join("."))
}

fn find(table: &DeTable<'_>, offset: usize, path: &mut Vec<String>) -> bool {
    for (key, value) in table.iter() {
        path.push(key.get_ref().to_string());
        // A table opened by a `[header]` does not span its body, so look inside every table.
        if let DeValue::Table(inner) = value.get_ref() {
            if find(inner, offset, path) {
                return true;
            }
        }
        if key.span().contains(&offset) || value.span().contains(&offset) {
            return true;
        }
        path.pop();
    }
    false
}

/// 1-based line where the dotted `key` is written (its table header for a table).
pub(super) fn line_of_key(text: &str, key: &str) -> Option<usize> {
    let doc = DeTable::parse(text).ok()?;
    let mut table = doc.get_ref();
    let mut parts = key.split('.').peekable();
    while let Some(part) = parts.next() {
        let (k, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == part)?;
        if parts.peek().is_none() {
            return Some(line_of_offset(text, k.span().start));
        }
        match v.get_ref() {
            DeValue::Table(inner) => table = inner,
            _ => return Some(line_of_offset(text, k.span().start)),
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str = "[a]\nx = 1\n\n[b]\ny = 2\nz = { w = 3 }\n";

    #[test]
    fn lines_of_keys() {
        assert_eq!(line_of_key(DOC, "a.x"), Some(2));
        assert_eq!(line_of_key(DOC, "b.y"), Some(5));
        assert_eq!(line_of_key(DOC, "b.z.w"), Some(6));
        assert_eq!(line_of_key(DOC, "b.q"), None);
    }

    #[test]
    fn key_at_offset() {
        let offset = DOC.find("y = 2").unwrap_or(0);
        assert_eq!(key_at(DOC, offset).as_deref(), Some("b.y"));
    }
}
