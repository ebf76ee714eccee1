//! The `.msg` parser and Rust generator behind `build.rs`.
//!
//! The `.msg` files in `msg/msg/` are the one source of truth: `build.rs` parses them with
//! [`parse_msg`] and writes serde structs with [`generate`]. Fields keep the file order,
//! because CDR (the DDS wire encoding) is positional: a struct serialises as its fields one
//! after the other, a sequence as a `u32` length and its elements, a string as a `u32` length
//! (including the terminating NUL) and its bytes.
//!
//! Supported (what the ROS 2 `.msg` grammar allows and this package needs): the primitive
//! types, `string` and bounded `string<=N`, unbounded `T[]`, bounded `T[<=N]` and fixed
//! `T[N]` arrays, nested types `pkg/Type` (`std_msgs/Header`, `builtin_interfaces/Time`,
//! `builtin_interfaces/Duration`) and same-package types, constants `TYPE NAME=VALUE`, default
//! values (parsed and ignored) and `#` comments (kept as doc comments).
//!
//! This file is also compiled into the library (`formation_msgs::codegen`) so it is unit
//! tested like any module.

use std::fmt;
use std::fmt::Write as _;

/// A primitive or string base type of a field.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BaseType {
    /// One of the ROS primitive types (`bool`, `byte`, `char`, `int8` .. `uint64`,
    /// `float32`, `float64`).
    Primitive(String),
    /// `string` or `string<=N` (the bound is not enforced on the Rust side).
    String { bound: Option<usize> },
    /// A nested message type; `package` is `None` for a same-package type.
    Nested {
        package: Option<String>,
        name: String,
    },
}

/// How a field repeats its base type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Array {
    Single,
    Unbounded,
    Bounded(usize),
    Fixed(usize),
}

/// The full type of a field.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldType {
    pub base: BaseType,
    pub array: Array,
}

/// One field, in file order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    pub name: String,
    pub ty: FieldType,
    /// The field's type exactly as written, e.g. `float64[]`.
    pub ros_type: String,
    /// Comment lines directly above the field and its trailing comment.
    pub doc: Vec<String>,
}

/// One constant `TYPE NAME=VALUE`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Constant {
    pub name: String,
    pub ty: String,
    pub value: String,
    pub doc: Vec<String>,
}

/// A parsed `.msg` file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MsgDef {
    pub package: String,
    pub name: String,
    /// Leading comment block of the file.
    pub doc: Vec<String>,
    pub fields: Vec<Field>,
    pub constants: Vec<Constant>,
}

/// A `.msg` file that failed to parse: the line (1-based) and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    pub file: String,
    pub line: usize,
    pub reason: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.file, self.line, self.reason)
    }
}

impl std::error::Error for ParseError {}

const PRIMITIVES: &[(&str, &str)] = &[
    ("bool", "bool"),
    ("byte", "u8"),
    ("char", "u8"),
    ("int8", "i8"),
    ("uint8", "u8"),
    ("int16", "i16"),
    ("uint16", "u16"),
    ("int32", "i32"),
    ("uint32", "u32"),
    ("int64", "i64"),
    ("uint64", "u64"),
    ("float32", "f32"),
    ("float64", "f64"),
];

const RUST_KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub",
    "ref", "return", "static", "struct", "super", "trait", "true", "type", "unsafe", "use",
    "where", "while", "yield",
];

fn primitive_rust(name: &str) -> Option<&'static str> {
    PRIMITIVES
        .iter()
        .find(|(ros, _)| *ros == name)
        .map(|(_, rust)| *rust)
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Parses a type token such as `float64[]`, `string<=8`, `uint8[4]`, `std_msgs/Header`.
pub fn parse_type(token: &str) -> Result<FieldType, String> {
    let (base_text, array) = match token.find('[') {
        None => (token, Array::Single),
        Some(open) => {
            let Some(inner) = token[open + 1..].strip_suffix(']') else {
                return Err(format!("'{token}': array brackets are not closed"));
            };
            let array = if inner.is_empty() {
                Array::Unbounded
            } else if let Some(n) = inner.strip_prefix("<=") {
                Array::Bounded(
                    n.parse()
                        .map_err(|_| format!("'{token}': bad array bound"))?,
                )
            } else {
                Array::Fixed(
                    inner
                        .parse()
                        .map_err(|_| format!("'{token}': bad array size"))?,
                )
            };
            (&token[..open], array)
        }
    };
    let base = if base_text == "string" {
        BaseType::String { bound: None }
    } else if let Some(n) = base_text.strip_prefix("string<=") {
        BaseType::String {
            bound: Some(
                n.parse()
                    .map_err(|_| format!("'{token}': bad string bound"))?,
            ),
        }
    } else if base_text == "wstring" || base_text.starts_with("wstring<=") {
        return Err(format!("'{token}': wstring is not supported"));
    } else if primitive_rust(base_text).is_some() {
        BaseType::Primitive(base_text.to_string())
    } else if let Some((pkg, name)) = base_text.split_once('/') {
        if !is_identifier(pkg) || !is_identifier(name) {
            return Err(format!("'{token}': not a type name"));
        }
        BaseType::Nested {
            package: Some(pkg.to_string()),
            name: name.to_string(),
        }
    } else if is_identifier(base_text) && base_text.starts_with(|c: char| c.is_ascii_uppercase()) {
        BaseType::Nested {
            package: None,
            name: base_text.to_string(),
        }
    } else {
        return Err(format!("'{token}': unknown type"));
    };
    Ok(FieldType { base, array })
}

/// Parses the text of one `.msg` file.
pub fn parse_msg(package: &str, name: &str, text: &str) -> Result<MsgDef, ParseError> {
    let file = format!("{package}/msg/{name}.msg");
    let fail = |line: usize, reason: String| ParseError {
        file: file.clone(),
        line,
        reason,
    };
    let mut def = MsgDef {
        package: package.to_string(),
        name: name.to_string(),
        doc: Vec::new(),
        fields: Vec::new(),
        constants: Vec::new(),
    };
    let mut pending: Vec<String> = Vec::new();
    let mut header_done = false;
    for (k, raw) in text.lines().enumerate() {
        let line_no = k + 1;
        let (code, comment) = match raw.find('#') {
            Some(p) => (raw[..p].trim(), Some(raw[p + 1..].trim().to_string())),
            None => (raw.trim(), None),
        };
        if code.is_empty() {
            match comment {
                Some(c) => pending.push(c),
                None => {
                    // A blank line ends the file's leading comment block.
                    if !header_done && def.fields.is_empty() && def.constants.is_empty() {
                        def.doc.append(&mut pending);
                        header_done = !def.doc.is_empty();
                    }
                    pending.clear();
                }
            }
            continue;
        }
        let mut doc = std::mem::take(&mut pending);
        if !header_done && def.fields.is_empty() && def.constants.is_empty() {
            // The first comment block directly above the first field documents the message.
            header_done = true;
            def.doc = doc.drain(..doc.len().saturating_sub(1)).collect();
        }
        doc.extend(comment);
        let (type_token, rest) = code
            .split_once(char::is_whitespace)
            .ok_or_else(|| fail(line_no, format!("'{code}': expected 'TYPE NAME'")))?;
        let rest = rest.trim();
        let ty = parse_type(type_token).map_err(|r| fail(line_no, r))?;
        if let Some((cname, value)) = rest.split_once('=') {
            let cname = cname.trim();
            let value = value.trim();
            if !is_identifier(cname) || cname.chars().any(|c| c.is_ascii_lowercase()) {
                return Err(fail(
                    line_no,
                    format!("constant '{cname}' must be UPPER_CASE"),
                ));
            }
            if ty.array != Array::Single || matches!(ty.base, BaseType::Nested { .. }) {
                return Err(fail(
                    line_no,
                    format!("constant '{cname}' must be primitive or string"),
                ));
            }
            if value.is_empty() {
                return Err(fail(line_no, format!("constant '{cname}' has no value")));
            }
            def.constants.push(Constant {
                name: cname.to_string(),
                ty: type_token.to_string(),
                value: value.to_string(),
                doc,
            });
            continue;
        }
        // `TYPE name [default]`
        let fname = rest.split_whitespace().next().unwrap_or_default();
        let valid = is_identifier(fname)
            && fname.chars().all(|c| !c.is_ascii_uppercase())
            && !fname.contains("__")
            && !fname.ends_with('_');
        if !valid {
            return Err(fail(
                line_no,
                format!("field name '{fname}' must be lower_snake_case (letter first)"),
            ));
        }
        if def.fields.iter().any(|f| f.name == fname) {
            return Err(fail(line_no, format!("field '{fname}' is declared twice")));
        }
        def.fields.push(Field {
            name: fname.to_string(),
            ty,
            ros_type: type_token.to_string(),
            doc,
        });
    }
    if def.fields.is_empty() {
        return Err(fail(0, "a message needs at least one field".to_string()));
    }
    Ok(def)
}

/// The Rust type of a field; nested types resolve through `crate::<package>::<Name>`.
pub fn rust_type(ty: &FieldType, own_package: &str) -> String {
    let base = match &ty.base {
        BaseType::Primitive(p) => primitive_rust(p).unwrap_or("()").to_string(),
        BaseType::String { .. } => "String".to_string(),
        BaseType::Nested { package, name } => match package.as_deref() {
            None => name.clone(),
            Some(p) if p == own_package => name.clone(),
            Some(p) => format!("crate::{p}::{name}"),
        },
    };
    match ty.array {
        Array::Single => base,
        Array::Unbounded | Array::Bounded(_) => format!("Vec<{base}>"),
        Array::Fixed(n) => format!("[{base}; {n}]"),
    }
}

fn rust_field_name(name: &str) -> String {
    if RUST_KEYWORDS.contains(&name) {
        format!("r#{name}")
    } else {
        name.to_string()
    }
}

fn constant_value(c: &Constant) -> Result<(String, String), String> {
    if c.ty == "string" || c.ty.starts_with("string<=") {
        let v = c.value.trim_matches(|ch| ch == '"' || ch == '\'');
        return Ok(("&str".to_string(), format!("{v:?}")));
    }
    let rust = primitive_rust(&c.ty).ok_or_else(|| format!("constant type {}", c.ty))?;
    let value = match rust {
        "bool" => match c.value.as_str() {
            "true" | "True" | "1" => "true".to_string(),
            "false" | "False" | "0" => "false".to_string(),
            v => return Err(format!("constant {} = {v} is not a bool", c.name)),
        },
        "f32" | "f64" => {
            let v: f64 = c
                .value
                .parse()
                .map_err(|_| format!("constant {} is not a number", c.name))?;
            format!("{v:?}")
        }
        _ => {
            let v: i128 = c
                .value
                .parse()
                .map_err(|_| format!("constant {} is not an integer", c.name))?;
            v.to_string()
        }
    };
    Ok((rust.to_string(), value))
}

fn write_doc(out: &mut String, indent: &str, lines: &[String]) {
    for l in lines {
        let _ = writeln!(out, "{indent}/// {l}");
    }
}

/// Generates the Rust module text for the messages of one package.
pub fn generate(defs: &[MsgDef]) -> Result<String, String> {
    let mut out = String::new();
    out.push_str("// Generated by formation_msgs/build.rs from msg/*.msg. Do not edit.\n\n");
    for def in defs {
        write_doc(&mut out, "", &def.doc);
        if !def.doc.is_empty() {
            out.push_str("///\n");
        }
        let _ = writeln!(out, "/// ROS 2 type `{}/msg/{}`.", def.package, def.name);
        out.push_str(
            "#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]\n",
        );
        let _ = writeln!(out, "pub struct {} {{", def.name);
        for f in &def.fields {
            write_doc(&mut out, "    ", &f.doc);
            let _ = writeln!(
                out,
                "    pub {}: {},",
                rust_field_name(&f.name),
                rust_type(&f.ty, &def.package)
            );
        }
        out.push_str("}\n\n");
        let _ = writeln!(out, "impl {} {{", def.name);
        let _ = writeln!(
            out,
            "    /// The ROS package.\n    pub const PACKAGE: &'static str = {:?};",
            def.package
        );
        let _ = writeln!(
            out,
            "    /// The message name.\n    pub const NAME: &'static str = {:?};",
            def.name
        );
        out.push_str(
            "    /// (field name, type as written in the .msg file), in file (wire) order.\n",
        );
        out.push_str("    pub const FIELDS: &'static [(&'static str, &'static str)] = &[\n");
        for f in &def.fields {
            let _ = writeln!(out, "        ({:?}, {:?}),", f.name, f.ros_type);
        }
        out.push_str("    ];\n");
        for c in &def.constants {
            let (ty, value) = constant_value(c).map_err(|e| format!("{}: {e}", def.name))?;
            write_doc(&mut out, "    ", &c.doc);
            let _ = writeln!(out, "    pub const {}: {ty} = {value};", c.name);
        }
        out.push_str("}\n\n");
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_types() {
        let t = parse_type("float64[]").unwrap();
        assert_eq!(t.base, BaseType::Primitive("float64".into()));
        assert_eq!(t.array, Array::Unbounded);
        assert_eq!(parse_type("uint8[4]").unwrap().array, Array::Fixed(4));
        assert_eq!(parse_type("int32[<=7]").unwrap().array, Array::Bounded(7));
        assert_eq!(
            parse_type("string<=12").unwrap().base,
            BaseType::String { bound: Some(12) }
        );
        assert_eq!(
            parse_type("std_msgs/Header").unwrap().base,
            BaseType::Nested {
                package: Some("std_msgs".into()),
                name: "Header".into()
            }
        );
        assert_eq!(
            parse_type("AgentState[]").unwrap().base,
            BaseType::Nested {
                package: None,
                name: "AgentState".into()
            }
        );
        assert!(parse_type("float65").is_err());
        assert!(parse_type("float64[").is_err());
        assert!(parse_type("wstring").is_err());
    }

    #[test]
    fn maps_to_rust_types() {
        let r = |s: &str| rust_type(&parse_type(s).unwrap(), "formation_msgs");
        assert_eq!(r("float64[]"), "Vec<f64>");
        assert_eq!(r("uint32"), "u32");
        assert_eq!(r("bool[]"), "Vec<bool>");
        assert_eq!(r("string"), "String");
        assert_eq!(r("byte[3]"), "[u8; 3]");
        assert_eq!(r("std_msgs/Header"), "crate::std_msgs::Header");
        assert_eq!(r("formation_msgs/AgentState"), "AgentState");
        assert_eq!(r("AgentState[<=3]"), "Vec<AgentState>");
    }

    const SAMPLE: &str = "\
# A sample.
# Second line.

# Header doc.
std_msgs/Header header
uint64 step  # the step
uint8 MODE_A = 1
string NAME=\"abc\"
float64 X_MAX=1.5
float64[] values [1.0, 2.0]
bool flag true
";

    #[test]
    fn parses_fields_in_order_with_constants_and_docs() {
        let d = parse_msg("p", "Sample", SAMPLE).unwrap();
        assert_eq!(d.doc, vec!["A sample.", "Second line."]);
        let names: Vec<_> = d.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["header", "step", "values", "flag"]);
        assert_eq!(d.fields[0].doc, vec!["Header doc."]);
        assert_eq!(d.fields[1].doc, vec!["the step"]);
        assert_eq!(d.constants.len(), 3);
        assert_eq!(d.constants[0].name, "MODE_A");
        let code = generate(&[d]).unwrap();
        assert!(code.contains("pub struct Sample {"));
        assert!(code.contains("pub header: crate::std_msgs::Header,"));
        assert!(code.contains("pub values: Vec<f64>,"));
        assert!(code.contains("pub const MODE_A: u8 = 1;"));
        assert!(code.contains("pub const NAME: &str = \"abc\";"));
        assert!(code.contains("pub const X_MAX: f64 = 1.5;"));
        let step = code.find("pub step").unwrap();
        let values = code.find("pub values").unwrap();
        assert!(step < values, "fields must stay in file order");
    }

    #[test]
    fn rejects_bad_lines_with_line_numbers() {
        let e = parse_msg("p", "Bad", "uint8 ok\nfloat64 BadName\n").unwrap_err();
        assert_eq!(e.line, 2);
        let e = parse_msg("p", "Bad", "uint8 a\nuint8 a\n").unwrap_err();
        assert!(e.reason.contains("twice"), "{e}");
        let e = parse_msg("p", "Bad", "notatype a\n").unwrap_err();
        assert!(e.reason.contains("unknown type"), "{e}");
        let e = parse_msg("p", "Bad", "uint8\n").unwrap_err();
        assert!(e.reason.contains("TYPE NAME"), "{e}");
        assert!(parse_msg("p", "Empty", "# nothing\n").is_err());
    }

    #[test]
    fn keyword_fields_are_raw_identifiers() {
        let d = parse_msg("p", "K", "uint8 type\n").unwrap();
        assert!(generate(&[d]).unwrap().contains("pub r#type: u8,"));
    }
}
