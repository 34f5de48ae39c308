//! PyYAML's choice and writing of a string scalar in block context, as `ros2 topic echo`
//! (PyYAML `yaml.dump`, `allow_unicode=True`, unlimited width) prints it: plain when the text
//! would read back as a string, else single-quoted, else double-quoted with escapes.
//! Implemented from PyYAML's documented behaviour (emitter analysis + YAML 1.1 resolvers).

fn is_break(c: char) -> bool {
    matches!(c, '\n' | '\u{85}' | '\u{2028}' | '\u{2029}')
}

fn is_ws_or_end(c: Option<char>) -> bool {
    matches!(
        c,
        None | Some('\0' | ' ' | '\t' | '\r' | '\n' | '\u{85}' | '\u{2028}' | '\u{2029}')
    )
}

/// Printable for PyYAML with unicode allowed.
fn printable(c: char) -> bool {
    c == '\n'
        || ('\x20'..='\x7e').contains(&c)
        || ((c == '\u{85}'
            || ('\u{a0}'..='\u{d7ff}').contains(&c)
            || ('\u{e000}'..='\u{fffd}').contains(&c)
            || ('\u{10000}'..'\u{10ffff}').contains(&c))
            && c != '\u{feff}')
}

/// A tiny cursor for the resolver patterns.
struct P<'a> {
    s: &'a [u8],
    i: usize,
}

impl P<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }
    fn eat(&mut self, f: impl Fn(u8) -> bool) -> bool {
        match self.peek() {
            Some(c) if f(c) => {
                self.i += 1;
                true
            }
            _ => false,
        }
    }
    fn eat_str(&mut self, t: &str) -> bool {
        if self.s[self.i..].starts_with(t.as_bytes()) {
            self.i += t.len();
            true
        } else {
            false
        }
    }
    fn many(&mut self, f: impl Fn(u8) -> bool) -> usize {
        let start = self.i;
        while self.eat(&f) {}
        self.i - start
    }
    fn sign(&mut self) {
        self.eat(|c| c == b'+' || c == b'-');
    }
    fn done(&self) -> bool {
        self.i == self.s.len()
    }
}

fn digit(c: u8) -> bool {
    c.is_ascii_digit()
}
fn digit_(c: u8) -> bool {
    c.is_ascii_digit() || c == b'_'
}

/// `(:[0-5]?[0-9])+` (sexagesimal groups).
fn sexagesimal(p: &mut P) -> bool {
    let mut n = 0;
    loop {
        let save = p.i;
        if !p.eat(|c| c == b':') {
            break;
        }
        match (p.peek(), p.s.get(p.i + 1).copied()) {
            (Some(a), Some(b)) if (b'0'..=b'5').contains(&a) && b.is_ascii_digit() => p.i += 2,
            (Some(a), _) if a.is_ascii_digit() => p.i += 1,
            _ => {
                p.i = save;
                break;
            }
        }
        n += 1;
    }
    n > 0
}

fn exponent(p: &mut P) {
    let save = p.i;
    if p.eat(|c| c == b'e' || c == b'E') && p.eat(|c| c == b'+' || c == b'-') && p.many(digit) > 0 {
        return;
    }
    p.i = save;
}

fn is_float(s: &str) -> bool {
    let alts: [fn(&mut P) -> bool; 5] = [
        |p| {
            p.sign();
            p.eat(digit)
                && {
                    p.many(digit_);
                    p.eat(|c| c == b'.')
                }
                && {
                    p.many(digit_);
                    exponent(p);
                    true
                }
        },
        |p| {
            p.eat(|c| c == b'.') && p.eat(digit) && {
                p.many(digit_);
                exponent(p);
                true
            }
        },
        |p| {
            p.sign();
            p.eat(digit)
                && {
                    p.many(digit_);
                    sexagesimal(p)
                }
                && p.eat(|c| c == b'.')
                && {
                    p.many(digit_);
                    true
                }
        },
        |p| {
            p.sign();
            p.eat_str(".inf") || p.eat_str(".Inf") || p.eat_str(".INF")
        },
        |p| p.eat_str(".nan") || p.eat_str(".NaN") || p.eat_str(".NAN"),
    ];
    alts.iter().any(|alt| {
        let mut p = P {
            s: s.as_bytes(),
            i: 0,
        };
        alt(&mut p) && p.done()
    })
}

fn is_int(s: &str) -> bool {
    let alts: [fn(&mut P) -> bool; 5] = [
        |p| {
            p.sign();
            p.eat_str("0b") && p.many(|c| c == b'0' || c == b'1' || c == b'_') > 0
        },
        |p| {
            p.sign();
            p.eat(|c| c == b'0') && p.many(|c| (b'0'..=b'7').contains(&c) || c == b'_') > 0
        },
        |p| {
            p.sign();
            p.eat(|c| c == b'0')
                || (p.eat(|c| (b'1'..=b'9').contains(&c)) && {
                    p.many(digit_);
                    true
                })
        },
        |p| {
            p.sign();
            p.eat_str("0x") && p.many(|c| c.is_ascii_hexdigit() || c == b'_') > 0
        },
        |p| {
            p.sign();
            p.eat(|c| (b'1'..=b'9').contains(&c)) && {
                p.many(digit_);
                sexagesimal(p)
            }
        },
    ];
    alts.iter().any(|alt| {
        let mut p = P {
            s: s.as_bytes(),
            i: 0,
        };
        alt(&mut p) && p.done()
    })
}

fn is_timestamp(s: &str) -> bool {
    let mut p = P {
        s: s.as_bytes(),
        i: 0,
    };
    let four = |p: &mut P| (0..4).all(|_| p.eat(digit));
    // yyyy-mm-dd
    {
        let mut q = P {
            s: s.as_bytes(),
            i: 0,
        };
        if four(&mut q)
            && q.eat(|c| c == b'-')
            && q.eat(digit)
            && q.eat(digit)
            && q.eat(|c| c == b'-')
            && q.eat(digit)
            && q.eat(digit)
            && q.done()
        {
            return true;
        }
    }
    let d12 = |p: &mut P| {
        p.eat(digit) && {
            p.eat(digit);
            true
        }
    };
    if !(four(&mut p) && p.eat(|c| c == b'-') && d12(&mut p) && p.eat(|c| c == b'-') && d12(&mut p))
    {
        return false;
    }
    if !(p.eat(|c| c == b'T' || c == b't') || p.many(|c| c == b' ' || c == b'\t') > 0) {
        return false;
    }
    if !(d12(&mut p)
        && p.eat(|c| c == b':')
        && p.eat(digit)
        && p.eat(digit)
        && p.eat(|c| c == b':')
        && p.eat(digit)
        && p.eat(digit))
    {
        return false;
    }
    if p.eat(|c| c == b'.') {
        p.many(digit);
    }
    let save = p.i;
    p.many(|c| c == b' ' || c == b'\t');
    if p.eat(|c| c == b'Z') {
    } else if p.eat(|c| c == b'+' || c == b'-') {
        if !d12(&mut p) {
            return false;
        }
        let s2 = p.i;
        if !(p.eat(|c| c == b':') && p.eat(digit) && p.eat(digit)) {
            p.i = s2;
        }
    } else {
        p.i = save;
    }
    p.done()
}

/// Whether a plain scalar with this text would be read back as a string (PyYAML's YAML 1.1
/// implicit resolvers: bool, float, int, merge, null, timestamp, value).
pub fn plain_is_str(s: &str) -> bool {
    const BOOLS: [&str; 18] = [
        "yes", "Yes", "YES", "no", "No", "NO", "true", "True", "TRUE", "false", "False", "FALSE",
        "on", "On", "ON", "off", "Off", "OFF",
    ];
    !(BOOLS.contains(&s)
        || matches!(s, "" | "~" | "null" | "Null" | "NULL" | "<<" | "=")
        || is_float(s)
        || is_int(s)
        || is_timestamp(s))
}

struct Analysis {
    allow_block_plain: bool,
    allow_single_quoted: bool,
}

fn analyze(s: &str) -> Analysis {
    let chars: Vec<char> = s.chars().collect();
    let n = chars.len();
    let mut block_indicators = s.starts_with("---") || s.starts_with("...");
    let mut line_breaks = false;
    let mut special = false;
    let (mut leading_space, mut leading_break, mut trailing_space, mut trailing_break) =
        (false, false, false, false);
    let (mut break_space, mut space_break) = (false, false);
    let (mut prev_space, mut prev_break) = (false, false);
    let mut preceded_by_ws = true;
    for (i, &c) in chars.iter().enumerate() {
        let followed_by_ws = is_ws_or_end(chars.get(i + 1).copied());
        if i == 0 {
            if "#,[]{}&*!|>'\"%@`".contains(c) {
                block_indicators = true;
            }
            if (c == '?' || c == ':' || c == '-') && followed_by_ws {
                block_indicators = true;
            }
        } else if (c == ':' && followed_by_ws) || (c == '#' && preceded_by_ws) {
            block_indicators = true;
        }
        if is_break(c) {
            line_breaks = true;
        }
        if !printable(c) {
            special = true;
        }
        if c == ' ' {
            leading_space |= i == 0;
            trailing_space |= i == n - 1;
            break_space |= prev_break;
            prev_space = true;
            prev_break = false;
        } else if is_break(c) {
            leading_break |= i == 0;
            trailing_break |= i == n - 1;
            space_break |= prev_space;
            prev_space = false;
            prev_break = true;
        } else {
            prev_space = false;
            prev_break = false;
        }
        preceded_by_ws = is_ws_or_end(Some(c));
    }
    let mut plain = !(leading_space || leading_break || trailing_space || trailing_break);
    let mut single = true;
    if break_space {
        plain = false;
        single = false;
    }
    if space_break || special {
        plain = false;
        single = false;
    }
    if line_breaks || block_indicators {
        plain = false;
    }
    Analysis {
        allow_block_plain: plain,
        allow_single_quoted: single,
    }
}

fn single_quoted(s: &str, indent: usize) -> String {
    let mut out = String::from("'");
    let chars: Vec<char> = s.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if is_break(c) {
            let start = i;
            while i < chars.len() && is_break(chars[i]) {
                i += 1;
            }
            // A single line break would fold into a space: PyYAML writes one extra.
            if chars[start] == '\n' {
                out.push('\n');
            }
            for &b in &chars[start..i] {
                out.push(if b == '\n' { '\n' } else { b });
            }
            out.push_str(&" ".repeat(indent));
            continue;
        }
        if c == '\'' {
            out.push_str("''");
        } else {
            out.push(c);
        }
        i += 1;
    }
    out.push('\'');
    out
}

fn double_quoted(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        let esc = match c {
            '\0' => Some("0"),
            '\x07' => Some("a"),
            '\x08' => Some("b"),
            '\t' => Some("t"),
            '\n' => Some("n"),
            '\x0b' => Some("v"),
            '\x0c' => Some("f"),
            '\r' => Some("r"),
            '\x1b' => Some("e"),
            '"' => Some("\""),
            '\\' => Some("\\"),
            '\u{85}' => Some("N"),
            '\u{2028}' => Some("L"),
            '\u{2029}' => Some("P"),
            _ => None,
        };
        let plain_ok = ('\x20'..='\x7e').contains(&c)
            || ('\u{a0}'..='\u{d7ff}').contains(&c)
            || ('\u{e000}'..='\u{fffd}').contains(&c);
        match esc {
            Some(e) => {
                out.push('\\');
                out.push_str(e);
            }
            None if plain_ok && c != '\u{feff}' => out.push(c),
            None if (c as u32) <= 0xff => out.push_str(&format!("\\x{:02X}", c as u32)),
            None if (c as u32) <= 0xffff => out.push_str(&format!("\\u{:04X}", c as u32)),
            None => out.push_str(&format!("\\U{:08X}", c as u32)),
        }
    }
    out.push('"');
    out
}

/// The string as PyYAML writes it as a block-context value; `indent` is the column that
/// continuation lines of a multi-line single-quoted scalar start at.
pub fn string_scalar(s: &str, indent: usize) -> String {
    let a = analyze(s);
    if plain_is_str(s) && a.allow_block_plain && !s.is_empty() {
        s.to_string()
    } else if a.allow_single_quoted {
        single_quoted(s, indent)
    } else {
        double_quoted(s)
    }
}
