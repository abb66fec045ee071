//! Generates the message structs of `cogmap-msgs` from the `.msg` files in the repository: the package's own
//! `msg/` folder (ROS package `cogmap`) and the standard definitions vendored in `crates/msgs/ros/<pkg>/msg/`.
//! Nothing outside the repository is read, so the crate builds with nothing but Rust installed.
//!
//! For every message it writes a struct (fields in file order, rosrust's names and Rust types), its
//! constants, its ROS 1 serialisation ([`Wire`](../src/wire.rs)) and its [`RosMessage`] facts: type name,
//! MD5 sum (genmsg's `compute_md5_text`: constants, then builtin fields as written and message fields as
//! `<md5> <name>`) and full definition (the text `rosbag record` stores: the file, then every dependency
//! depth-first at its first use under a line of 80 `=` and `MSG: <type>`).
use md5::{Digest, Md5};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::{env, fs};

const BUILTIN: [&str; 16] = [
    "bool", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32", "float64", "string",
    "time", "duration", "byte", "char",
];

const KEYWORDS: [&str; 10] = ["type", "match", "ref", "mod", "fn", "struct", "use", "loop", "move", "box"];

#[derive(Debug, Clone)]
enum Array {
    None,
    Var,
    Fixed(usize),
}

#[derive(Debug, Clone)]
struct Field {
    /// The type as written, with its array suffix (`float64[36]`): genmsg hashes builtin fields this way.
    written: String,
    /// A builtin name or a resolved `pkg/Name`.
    base: String,
    array: Array,
    name: String,
}

#[derive(Debug)]
struct Constant {
    ty: String,
    name: String,
    value: String,
}

#[derive(Debug)]
struct Msg {
    text: String,
    fields: Vec<Field>,
    constants: Vec<Constant>,
}

fn parse(pkg: &str, text: &str, file: &Path) -> Msg {
    let mut fields = Vec::new();
    let mut constants = Vec::new();
    for raw in text.lines() {
        let line = raw.trim();
        let Some((ty, rest)) = line.split_once(char::is_whitespace) else {
            assert!(line.is_empty() || line.starts_with('#'), "{}: cannot parse `{raw}`", file.display());
            continue;
        };
        if ty.starts_with('#') {
            continue;
        }
        let rest = rest.trim_start();
        if let Some((name, value)) = rest.split_once('=') {
            if !name.contains('#') {
                let value = if ty == "string" { value.trim() } else { value.split('#').next().unwrap_or("").trim() };
                constants.push(Constant { ty: ty.into(), name: name.trim().into(), value: value.into() });
                continue;
            }
        }
        let name = rest.split('#').next().unwrap_or("").trim().to_string();
        assert!(!name.is_empty() && !name.contains(char::is_whitespace), "{}: bad field `{raw}`", file.display());
        let (base, array) = match ty.split_once('[') {
            None => (ty, Array::None),
            Some((b, "]")) => (b, Array::Var),
            Some((b, n)) => {
                let n = n.trim_end_matches(']').parse().unwrap_or_else(|e| panic!("{}: `{raw}`: {e}", file.display()));
                (b, Array::Fixed(n))
            }
        };
        let base = match base {
            b if BUILTIN.contains(&b) => b.to_string(),
            "Header" => "std_msgs/Header".to_string(),
            b if b.contains('/') => b.to_string(),
            b => format!("{pkg}/{b}"),
        };
        fields.push(Field { written: ty.into(), base, array, name });
    }
    Msg { text: text.to_string(), fields, constants }
}

fn read_package(pkg: &str, dir: &Path, msgs: &mut BTreeMap<String, Msg>) {
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut files: Vec<PathBuf> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .map(|e| e.expect("read a msg folder entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "msg"))
        .collect();
    files.sort();
    for path in files {
        println!("cargo:rerun-if-changed={}", path.display());
        let text = fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        let name = path.file_stem().expect("file stem").to_string_lossy().into_owned();
        msgs.insert(format!("{pkg}/{name}"), parse(pkg, &text, &path));
    }
}

fn md5_of(ty: &str, msgs: &BTreeMap<String, Msg>, memo: &mut BTreeMap<String, String>) -> String {
    if let Some(m) = memo.get(ty) {
        return m.clone();
    }
    let msg = msgs.get(ty).unwrap_or_else(|| panic!("message type {ty} is used but not defined"));
    let mut lines = Vec::new();
    for c in &msg.constants {
        lines.push(format!("{} {}={}", c.ty, c.name, c.value));
    }
    for f in &msg.fields {
        if BUILTIN.contains(&f.base.as_str()) {
            lines.push(format!("{} {}", f.written, f.name));
        } else {
            lines.push(format!("{} {}", md5_of(&f.base, msgs, memo), f.name));
        }
    }
    let sum: String = Md5::digest(lines.join("\n").as_bytes()).iter().map(|b| format!("{b:02x}")).collect();
    memo.insert(ty.to_string(), sum.clone());
    sum
}

fn definition(ty: &str, msgs: &BTreeMap<String, Msg>) -> String {
    fn visit(ty: &str, msgs: &BTreeMap<String, Msg>, order: &mut Vec<String>) {
        for f in &msgs[ty].fields {
            if !BUILTIN.contains(&f.base.as_str()) && !order.contains(&f.base) {
                order.push(f.base.clone());
                visit(&f.base, msgs, order);
            }
        }
    }
    let mut order = Vec::new();
    visit(ty, msgs, &mut order);
    let mut out = msgs[ty].text.trim().to_string();
    for dep in order {
        out.push_str("\n\n");
        out.push_str(&"=".repeat(80));
        let _ = write!(out, "\nMSG: {dep}\n{}", msgs[&dep].text.trim());
    }
    out.push('\n');
    out
}

fn rust_base(base: &str, pkg: &str) -> String {
    match base {
        "bool" => "bool".into(),
        "int8" => "i8".into(),
        "uint8" | "byte" | "char" => "u8".into(),
        "int16" => "i16".into(),
        "uint16" => "u16".into(),
        "int32" => "i32".into(),
        "uint32" => "u32".into(),
        "int64" => "i64".into(),
        "uint64" => "u64".into(),
        "float32" => "f32".into(),
        "float64" => "f64".into(),
        "string" => "::std::string::String".into(),
        "time" => "crate::Time".into(),
        "duration" => "crate::Duration".into(),
        m => {
            let (p, n) = m.split_once('/').expect("pkg/Name");
            if p == pkg {
                n.to_string()
            } else {
                format!("super::{p}::{n}")
            }
        }
    }
}

fn ident(name: &str) -> String {
    if KEYWORDS.contains(&name) {
        format!("{name}_")
    } else {
        name.to_string()
    }
}

fn generate(msgs: &BTreeMap<String, Msg>) -> String {
    let mut memo = BTreeMap::new();
    let packages: BTreeSet<&str> = msgs.keys().map(|k| k.split('/').next().expect("pkg")).collect();
    let mut out = String::new();
    for pkg in packages {
        let _ = writeln!(out, "/// Messages of the ROS package `{pkg}`.\npub mod {pkg} {{");
        for (ty, msg) in msgs.iter().filter(|(k, _)| k.split('/').next() == Some(pkg)) {
            let name = ty.split('/').nth(1).expect("Name");
            let md5 = md5_of(ty, msgs, &mut memo);
            let _ = writeln!(
                out,
                "    /// `{ty}` (MD5 `{md5}`).\n    #[derive(Clone, Debug, PartialEq)]\n    pub struct {name} {{"
            );
            let mut default = String::new();
            let mut write = String::new();
            let mut read = String::new();
            for f in &msg.fields {
                let base = rust_base(&f.base, pkg);
                let id = ident(&f.name);
                let rust = match f.array {
                    Array::None => base,
                    Array::Var => format!("::std::vec::Vec<{base}>"),
                    Array::Fixed(n) => format!("[{base}; {n}]"),
                };
                let _ = writeln!(out, "        /// `{}`.\n        pub {id}: {rust},", f.written);
                let init = match f.array {
                    Array::Fixed(_) => "::std::array::from_fn(|_| Default::default())",
                    _ => "Default::default()",
                };
                let _ = writeln!(default, "                {id}: {init},");
                let _ = writeln!(write, "            crate::wire::Wire::write(&self.{id}, w);");
                let _ = writeln!(read, "                {id}: crate::wire::Wire::read(r)?,");
            }
            let _ = writeln!(out, "    }}");
            let _ = writeln!(
                out,
                "    impl Default for {name} {{\n        fn default() -> Self {{\n            Self {{\n{default}            }}\n        }}\n    }}"
            );
            if !msg.constants.is_empty() {
                let _ = writeln!(out, "    impl {name} {{");
                for c in &msg.constants {
                    let (t, v) = match c.ty.as_str() {
                        "string" => ("&'static str".to_string(), format!("{:?}", c.value)),
                        "bool" => ("bool".to_string(), (c.value != "0" && c.value != "false").to_string()),
                        t => (rust_base(t, pkg), c.value.clone()),
                    };
                    let _ = writeln!(
                        out,
                        "        /// `{} {}={}`.\n        pub const {}: {t} = {v};",
                        c.ty, c.name, c.value, c.name
                    );
                }
                let _ = writeln!(out, "    }}");
            }
            let _ = writeln!(
                out,
                "    impl crate::wire::Wire for {name} {{\n        fn write(&self, w: &mut ::std::vec::Vec<u8>) {{\n            let _ = w;\n{write}        }}\n        fn read(r: &mut crate::wire::Reader<'_>) -> ::std::result::Result<Self, crate::DecodeError> {{\n            let _ = &r;\n            Ok(Self {{\n{read}            }})\n        }}\n    }}"
            );
            let has_header = msg.fields.iter().any(|f| f.name == "header" && f.base == "std_msgs/Header");
            let header = if has_header {
                "        fn header_mut(&mut self) -> Option<&mut super::std_msgs::Header> {\n            Some(&mut self.header)\n        }\n"
            } else {
                ""
            };
            let _ = writeln!(
                out,
                "    impl crate::RosMessage for {name} {{\n        const TYPE: &'static str = {ty:?};\n        const MD5: &'static str = {md5:?};\n        const DEFINITION: &'static str = {:?};\n{header}    }}",
                definition(ty, msgs)
            );
        }
        let _ = writeln!(out, "}}");
    }
    out
}

fn main() {
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let mut msgs = BTreeMap::new();
    let vendored = manifest.join("ros");
    println!("cargo:rerun-if-changed={}", vendored.display());
    let mut pkgs: Vec<PathBuf> = fs::read_dir(&vendored)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", vendored.display()))
        .map(|e| e.expect("read ros/ entry").path())
        .filter(|p| p.join("msg").is_dir())
        .collect();
    pkgs.sort();
    for dir in pkgs {
        let pkg = dir.file_name().expect("package folder").to_string_lossy().into_owned();
        read_package(&pkg, &dir.join("msg"), &mut msgs);
    }
    read_package("cogmap", &manifest.join("../../msg"), &mut msgs);
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("messages.rs");
    fs::write(&out, generate(&msgs)).unwrap_or_else(|e| panic!("cannot write {}: {e}", out.display()));
}
