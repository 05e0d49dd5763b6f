//! Build script of the TowedSystem FMU.
//!
//! 1. Reads `modelDescription/modelDescription.xml` (the single source of truth for the
//!    interface), checks it, and generates `$OUT_DIR/vars.rs`: the GUID, one value-reference
//!    constant per variable and the variable table (`src/fmi2/vars.rs` includes it).
//! 2. Unless `TOWED_SYSTEM_NESTED` (recursion guard) or `TOWED_SYSTEM_SKIP_FMU` (for
//!    `cargo check`, clippy, IDEs) is set: runs a nested build of this package's library
//!    (profile `fmu`: release code, no debug information) in a separate target directory and
//!    packages `fmu/TowedSystem.fmu` (modelDescription.xml with the GUID filled in,
//!    binaries/linux64/TowedSystem.so, documentation/index.html). The nested build is
//!    portable: `cargo-zigbuild build --target x86_64-unknown-linux-gnu.2.17` links against
//!    glibc 2.17's symbol versions; ziglang and cargo-zigbuild are installed from the Python
//!    package index into `<target>/portable-toolchain/venv` when missing, and a machine where
//!    that fails gets an error saying what to do, never a silently non-portable binary.
//!    `TOWED_SYSTEM_NATIVE_FMU=1` opts in to a plain native `cargo build` instead, which the
//!    packaged description and documentation then state. The old archive is deleted first,
//!    so a failed build never leaves a stale one behind. The archive's zip comment records a
//!    hash of every input and the build mode; a run with the skip variable deletes an
//!    archive whose hash no longer matches.

use std::collections::BTreeSet;
use std::env;
use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, SystemTime};

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

const XML: &str = "modelDescription/modelDescription.xml";
const DOC: &str = "modelDescription/documentation/index.html";
const GUARD: &str = "TOWED_SYSTEM_NESTED";
const SKIP: &str = "TOWED_SYSTEM_SKIP_FMU";
const FMU: &str = "fmu/TowedSystem.fmu";
/// Opt-in (`=1`) to a plain native build of the FMU's binary instead of the portable one.
const NATIVE: &str = "TOWED_SYSTEM_NATIVE_FMU";
/// The portable binary: x86-64 Linux, linked against glibc 2.17's symbol versions (the
/// manylinux2014 baseline) by cargo-zigbuild, whose target suffix selects the glibc version.
const PORTABLE_TARGET: &str = "x86_64-unknown-linux-gnu";
const PORTABLE_GLIBC: &str = "2.17";
/// The portable toolchain, from the Python package index, installed into
/// `<target>/portable-toolchain/venv` (or `$TOWED_SYSTEM_TOOLCHAIN_DIR/venv`) when missing,
/// with the Python interpreter `$TOWED_SYSTEM_PYTHON` (default `python3`).
const TOOLCHAIN: [&str; 2] = ["ziglang==0.17.1", "cargo-zigbuild==0.24.1"];
const TOOLCHAIN_DIR: &str = "TOWED_SYSTEM_TOOLCHAIN_DIR";
const PYTHON: &str = "TOWED_SYSTEM_PYTHON";
/// The Cargo profile of the packaged binary (Cargo.toml: release without debug information).
const FMU_PROFILE: &str = "fmu";

/// One `<ScalarVariable>` of the description.
#[derive(Debug)]
struct Var {
    name: String,
    vr: u32,
    ty: String,
    causality: String,
    variability: String,
    initial: Option<String>,
    description: String,
    unit: Option<String>,
    start: Option<String>,
    min: Option<String>,
    max: Option<String>,
}

fn main() {
    let started = SystemTime::now();
    let root = PathBuf::from(env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let out = PathBuf::from(env::var("OUT_DIR").expect("OUT_DIR"));
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed={XML}");
    println!("cargo:rerun-if-changed={DOC}");
    println!("cargo:rerun-if-env-changed={GUARD}");
    println!("cargo:rerun-if-env-changed={SKIP}");
    println!("cargo:rerun-if-env-changed={NATIVE}");

    let text =
        fs::read_to_string(root.join(XML)).unwrap_or_else(|e| panic!("cannot read {XML}: {e}"));
    let guid = guid_of(&text);
    let vars = parse(&text).unwrap_or_else(|e| panic!("{XML}: {e}"));
    let code = generate(&vars, &guid);
    write_if_changed(&out.join("vars.rs"), code.as_bytes());

    if env::var_os(GUARD).is_some() {
        return;
    }
    write_osp_sidecar(&root, &text, &vars, started);
    // The archive depends on every source of the library (not on src/main.rs or src/bin).
    let inputs = archive_inputs(&root);
    for f in &inputs {
        println!(
            "cargo:rerun-if-changed={}",
            f.strip_prefix(&root).unwrap_or(f).display()
        );
    }
    let stamp = format!("towed_system sources {}", sources_hash(&root, &inputs));
    if env::var_os(SKIP).is_some() {
        // No nested build; but an archive built from other sources must not survive.
        // (The build mode after the sources' hash does not matter here.)
        if archive_stamp(&root.join(FMU)).is_some_and(|s| s.split(" build ").next() != Some(&stamp))
        {
            let _ = fs::remove_file(root.join(FMU));
        }
        return;
    }
    // A deleted archive is rebuilt: the path is missing, so cargo reruns this script.
    println!("cargo:rerun-if-changed={FMU}");

    let fmu = root.join(FMU);
    let _ = fs::remove_file(&fmu);
    let bin = nested_build(&root, &out);
    let xml = bin.describe(&text.replace("@GUID@", &guid));
    let doc =
        fs::read_to_string(root.join(DOC)).unwrap_or_else(|e| panic!("cannot read {DOC}: {e}"));
    let doc = doc
        .replace("<!-- VARIABLES -->", &variables_html(&vars))
        .replace("<!-- PLATFORMS -->", &bin.platforms_html());
    package(
        &fmu,
        &xml,
        &bin,
        &doc,
        &format!("{stamp} build {}", bin.mode()),
    );
    // Date the archive before this run started, so that cargo's rerun-if-changed check
    // (file newer than the start of the last run) does not see our own output as a change.
    let earlier = started
        .checked_sub(Duration::from_secs(2))
        .unwrap_or(started);
    if let Ok(f) = fs::File::options().write(true).open(&fmu) {
        let _ = f.set_modified(earlier);
    }
}

/// `{8-4-4-4-12}` hex digest of the description text (two FNV-1a 64 hashes), stable for
/// equal text: the GUID changes exactly when the description changes.
fn guid_of(text: &str) -> String {
    let fnv = |seed: u64| {
        let mut h = seed;
        for &b in text.as_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        h
    };
    let (a, b) = (fnv(0xcbf2_9ce4_8422_2325), fnv(0x6c62_272e_07bb_0142));
    let hex = format!("{a:016x}{b:016x}");
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    )
}

fn attrs(e: &BytesStart) -> Result<Vec<(String, String)>, String> {
    let mut v = Vec::new();
    for a in e.attributes() {
        let a = a.map_err(|e| e.to_string())?;
        let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
        let val = a.unescape_value().map_err(|e| e.to_string())?.into_owned();
        v.push((key, val));
    }
    Ok(v)
}

fn get(a: &[(String, String)], k: &str) -> Option<String> {
    a.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone())
}

/// Parses the variables and checks what the generated code and the importer rely on.
fn parse(text: &str) -> Result<Vec<Var>, String> {
    let mut reader = Reader::from_str(text);
    reader.config_mut().trim_text(true);
    let mut vars: Vec<Var> = Vec::new();
    let mut current: Option<Var> = None;
    let mut section = String::new();
    let mut outputs: Vec<usize> = Vec::new();
    let mut initial_unknowns: Vec<usize> = Vec::new();
    loop {
        let ev = reader
            .read_event()
            .map_err(|e| format!("XML error at {}: {e}", reader.buffer_position()))?;
        let (e, empty) = match &ev {
            Event::Start(e) => (e.clone(), false),
            Event::Empty(e) => (e.clone(), true),
            Event::End(e) => {
                if e.name().as_ref() == b"ScalarVariable" {
                    let v = current.take().ok_or("unbalanced ScalarVariable")?;
                    if v.ty.is_empty() {
                        return Err(format!("variable {} has no type element", v.name));
                    }
                    vars.push(v);
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        let a = attrs(&e)?;
        match name.as_str() {
            "ScalarVariable" => {
                let req = |k: &str| get(&a, k).ok_or_else(|| format!("a ScalarVariable lacks {k}"));
                let vname = req("name")?;
                let vr = req("valueReference")?
                    .parse::<u32>()
                    .map_err(|e| format!("{vname}: valueReference: {e}"))?;
                let v = Var {
                    name: vname,
                    vr,
                    ty: String::new(),
                    causality: get(&a, "causality").unwrap_or_else(|| "local".into()),
                    variability: get(&a, "variability").unwrap_or_else(|| "continuous".into()),
                    initial: get(&a, "initial"),
                    description: get(&a, "description").unwrap_or_default(),
                    unit: None,
                    start: None,
                    min: None,
                    max: None,
                };
                if v.description.is_empty() {
                    return Err(format!("variable {} has no description", v.name));
                }
                if empty {
                    return Err(format!("variable {} has no type element", v.name));
                }
                current = Some(v);
            }
            "Real" | "Integer" | "Boolean" | "String" | "Enumeration" if current.is_some() => {
                if name != "Real" && name != "Integer" {
                    return Err(format!("type {name} is not supported by the FMI layer"));
                }
                let v = current.as_mut().ok_or("type outside a variable")?;
                v.ty = name.clone();
                v.unit = get(&a, "unit");
                v.start = get(&a, "start");
                v.min = get(&a, "min");
                v.max = get(&a, "max");
                for s in [&v.start, &v.min, &v.max].into_iter().flatten() {
                    s.parse::<f64>()
                        .map_err(|e| format!("{}: number {s}: {e}", v.name))?;
                }
            }
            "Outputs" | "InitialUnknowns" | "Derivatives" => section = name.clone(),
            "Unknown" => {
                let idx = get(&a, "index").ok_or("Unknown without index")?;
                let idx = idx
                    .parse::<usize>()
                    .map_err(|e| format!("Unknown index {idx}: {e}"))?;
                match section.as_str() {
                    "Outputs" => outputs.push(idx),
                    "InitialUnknowns" => initial_unknowns.push(idx),
                    _ => {}
                }
            }
            _ => {}
        }
    }
    let mut names = BTreeSet::new();
    let mut vrs = BTreeSet::new();
    for v in &vars {
        if !names.insert(v.name.clone()) {
            return Err(format!("duplicate name {}", v.name));
        }
        if !vrs.insert(v.vr) {
            return Err(format!("duplicate valueReference {} ({})", v.vr, v.name));
        }
    }
    let expect: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == "output")
        .map(|(i, _)| i + 1)
        .collect();
    if outputs != expect {
        return Err(format!(
            "ModelStructure/Outputs {outputs:?} must list every output, in order: {expect:?}"
        ));
    }
    let expect_init: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == "output" && v.initial.as_deref() != Some("exact"))
        .map(|(i, _)| i + 1)
        .collect();
    if initial_unknowns != expect_init {
        return Err(format!(
            "ModelStructure/InitialUnknowns {initial_unknowns:?} must be {expect_init:?}"
        ));
    }
    Ok(vars)
}

/// `cable.station[3].x` → `CABLE_STATION_3_X`.
fn ident(name: &str) -> String {
    let mut s = String::new();
    let mut prev_lower = false;
    for c in name.chars() {
        if c.is_ascii_uppercase() && prev_lower {
            s.push('_');
        }
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_uppercase());
            prev_lower = c.is_ascii_lowercase() || c.is_ascii_digit();
        } else {
            if !s.ends_with('_') {
                s.push('_');
            }
            prev_lower = false;
        }
    }
    s.trim_end_matches('_').to_string()
}

fn opt(v: &Option<String>) -> String {
    match v {
        Some(x) => format!("Some({:?})", x.parse::<f64>().unwrap_or(f64::NAN)),
        None => "None".into(),
    }
}

fn generate(vars: &[Var], guid: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "// Generated by build.rs from {XML}. Do not edit.\n");
    let _ = writeln!(
        s,
        "/// The GUID of this FMU: a hash of the model description."
    );
    let _ = writeln!(s, "pub const GUID: &str = {guid:?};\n");
    for v in vars {
        let _ = writeln!(
            s,
            "/// Value reference of `{}` ({}, {}).",
            v.name, v.ty, v.causality
        );
        let _ = writeln!(s, "pub const {}: u32 = {};", ident(&v.name), v.vr);
    }
    // Indexed names (`a.b[k].c`) also get an array constant `A_B_C: [u32; n]`.
    let mut groups: Vec<(String, Vec<(usize, u32)>)> = Vec::new();
    for v in vars {
        if let (Some(o), Some(c)) = (v.name.find('['), v.name.find(']')) {
            let k: usize = v.name[o + 1..c].parse().unwrap_or(usize::MAX);
            let key = ident(&format!("{}{}", &v.name[..o], &v.name[c + 1..]));
            match groups.iter_mut().find(|(g, _)| *g == key) {
                Some((_, list)) => list.push((k, v.vr)),
                None => groups.push((key, vec![(k, v.vr)])),
            }
        }
    }
    for (key, mut list) in groups {
        list.sort();
        assert!(
            list.iter().enumerate().all(|(i, (k, _))| i == *k),
            "indices of {key} must be 0..n"
        );
        let vrs: Vec<String> = list.iter().map(|(_, vr)| vr.to_string()).collect();
        let _ = writeln!(
            s,
            "/// Value references of the indexed variables `{key}`, by index."
        );
        let _ = writeln!(
            s,
            "pub const {key}: [u32; {}] = [{}];",
            list.len(),
            vrs.join(", ")
        );
    }
    let _ = writeln!(
        s,
        "\n/// Every variable of the model description, sorted by value reference."
    );
    let _ = writeln!(s, "pub const VARIABLES: &[Variable] = &[");
    let mut sorted: Vec<&Var> = vars.iter().collect();
    sorted.sort_by_key(|v| v.vr);
    for v in sorted {
        let causality = match v.causality.as_str() {
            "input" => "Input",
            "output" => "Output",
            "parameter" => "Parameter",
            other => panic!(
                "{}: causality {other} is not supported by the FMI layer",
                v.name
            ),
        };
        let variability = match v.variability.as_str() {
            "fixed" => "Fixed",
            "tunable" => "Tunable",
            "discrete" => "Discrete",
            "continuous" => "Continuous",
            other => panic!(
                "{}: variability {other} is not supported by the FMI layer",
                v.name
            ),
        };
        let _ = writeln!(
            s,
            "    Variable {{ name: {:?}, vr: {}, ty: VarType::{}, causality: Causality::{causality}, variability: Variability::{variability}, unit: {:?}, start: {}, min: {}, max: {} }},",
            v.name,
            v.vr,
            v.ty,
            v.unit.as_deref().unwrap_or(""),
            opt(&v.start),
            opt(&v.min),
            opt(&v.max)
        );
    }
    let _ = writeln!(s, "];");
    s
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The variable table of the documentation, from the description.
fn variables_html(vars: &[Var]) -> String {
    let mut s = String::from(
        "<table>\n<tr><th>Name</th><th>Causality</th><th>Type</th><th>Unit</th><th>Start</th><th>Min</th><th>Max</th><th>VR</th><th>Description</th></tr>\n",
    );
    for v in vars {
        let o = |x: &Option<String>| x.clone().unwrap_or_default();
        let _ = writeln!(
            s,
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            html_escape(&v.name),
            v.causality,
            v.ty,
            html_escape(&o(&v.unit)),
            o(&v.start),
            o(&v.min),
            o(&v.max),
            v.vr,
            html_escape(&v.description)
        );
    }
    s.push_str("</table>");
    s
}

fn write_if_changed(path: &Path, bytes: &[u8]) {
    if fs::read(path).map(|old| old == bytes).unwrap_or(false) {
        return;
    }
    fs::write(path, bytes).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
}

/// Every file the archive is built from: the library sources, the description, the manifest.
fn archive_inputs(root: &Path) -> Vec<PathBuf> {
    let mut v = lib_sources(&root.join("src"));
    for f in ["Cargo.toml", "Cargo.lock", "build.rs", XML, DOC] {
        v.push(root.join(f));
    }
    v
}

/// FNV-1a 64 over the paths and contents of `files`: the archive's zip comment records it,
/// so a run with the skip variable can tell a stale archive from a fresh one.
fn sources_hash(root: &Path, files: &[PathBuf]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for f in files {
        let rel = f
            .strip_prefix(root)
            .unwrap_or(f)
            .to_string_lossy()
            .into_owned();
        for &b in rel
            .as_bytes()
            .iter()
            .chain(&[0u8])
            .chain(fs::read(f).unwrap_or_default().iter())
        {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

/// The zip comment of an existing archive.
fn archive_stamp(fmu: &Path) -> Option<String> {
    let f = fs::File::open(fmu).ok()?;
    let z = zip::ZipArchive::new(f).ok()?;
    Some(String::from_utf8_lossy(z.comment()).into_owned())
}

/// Every file under `src/` that the library is built from (everything but main.rs and bin/).
fn lib_sources(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = fs::read_dir(&d) else { continue };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                if d == dir && p.file_name().is_some_and(|n| n == "bin") {
                    continue;
                }
                stack.push(p);
            } else if !(d == dir && p.file_name().is_some_and(|n| n == "main.rs")) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The library the archive carries, and how it was built.
struct Binary {
    library: PathBuf,
    /// FMI 2.0 platform folder (`binaries/<platform>/`) and file extension in the archive.
    platform: &'static str,
    extension: &'static str,
    /// The Rust target triple it was built for.
    target: String,
    /// A plain native build (`TOWED_SYSTEM_NATIVE_FMU=1`) rather than the portable one.
    native: bool,
}

impl Binary {
    /// The build mode recorded in the archive's zip comment.
    fn mode(&self) -> String {
        if self.native {
            format!("native {}", self.target)
        } else {
            format!("portable {PORTABLE_TARGET}.{PORTABLE_GLIBC}")
        }
    }

    /// The model description as packaged: a native build says so in the root element's
    /// `description` attribute.
    fn describe(&self, xml: &str) -> String {
        if !self.native {
            return xml.to_string();
        }
        let root = xml
            .find("<fmiModelDescription")
            .unwrap_or_else(|| panic!("{XML}: no fmiModelDescription element"));
        let key = "description=\"";
        let at = xml[root..]
            .find(key)
            .map(|i| root + i + key.len())
            .unwrap_or_else(|| panic!("{XML}: fmiModelDescription has no description"));
        let end = at
            + xml[at..]
                .find('"')
                .unwrap_or_else(|| panic!("{XML}: unterminated description"));
        format!(
            "{} NATIVE BUILD ({NATIVE}=1, {}): the binary needs the C library of the machine \
             it was built on, or newer; its portability was not checked.{}",
            &xml[..end],
            self.target,
            &xml[end..]
        )
    }

    /// The documentation's paragraph on the binary the archive carries.
    fn platforms_html(&self) -> String {
        let entry = format!("binaries/{}/TowedSystem.{}", self.platform, self.extension);
        if self.native {
            format!(
                "<p><b>This archive holds a native build</b> (<code>{NATIVE}=1</code>) for \
                 <code>{}</code>: <code>{entry}</code>, built and linked on the build machine. \
                 It needs that machine's C library (on Linux: its glibc version) or newer, and its \
                 portability was not checked; the description of the model says so too.</p>",
                self.target
            )
        } else {
            format!(
                "<p>This archive carries one binary, <code>{entry}</code>, for x86-64 Linux with \
                 glibc {PORTABLE_GLIBC} or newer (the manylinux2014 baseline: CentOS/RHEL 7 and \
                 later, including Rocky 8 and 9; Ubuntu 14.04 and later; Debian 8 and later). It is \
                 linked by cargo-zigbuild against glibc {PORTABLE_GLIBC}'s symbol versions, needs \
                 no library beyond glibc's own (libc, libm, libpthread, libdl, the loader) and \
                 GCC's libgcc_s, is baseline x86-64 code (SSE2) but for the AVX2 copies of its \
                 SIMD kernels, which run only on a CPU that has AVX2 and give the same results, \
                 and carries no debug information.</p>"
            )
        }
    }
}

/// The Cargo target directory of the outer build.
fn target_dir(root: &Path, out_dir: &Path) -> PathBuf {
    // OUT_DIR = <target>/[<triple>/]<profile>/build/<pkg>-<hash>/out.
    let triple = env::var("TARGET").unwrap_or_default();
    let up = out_dir.ancestors().nth(4).map(Path::to_path_buf);
    match up {
        Some(p) if !triple.is_empty() && p.file_name().is_some_and(|n| n == triple.as_str()) => {
            p.parent().map(Path::to_path_buf).unwrap_or(p)
        }
        Some(p) => p,
        None => root.join("target"),
    }
}

/// Builds the cdylib (profile `fmu`) in its own target directory: the portable binary by
/// default, a plain native one with `TOWED_SYSTEM_NATIVE_FMU=1`. Panics, naming what to do,
/// when the portable toolchain cannot be had: never a silent fallback to a native build.
fn nested_build(root: &Path, out_dir: &Path) -> Binary {
    let target = target_dir(root, out_dir);
    let nested = target.join("fmu-nested");
    let native = match env::var(NATIVE) {
        Err(_) => false,
        Ok(v) if v.is_empty() || v == "0" => false,
        Ok(v) if v == "1" => true,
        Ok(v) => panic!("{NATIVE}={v}: set it to 1 for a native build of the FMU, or unset it"),
    };
    let triple = if native {
        env::var("TARGET").expect("TARGET")
    } else {
        PORTABLE_TARGET.to_string()
    };
    let (platform, file, extension) = fmi_platform(&triple);
    let mut cmd = if native {
        let cargo = env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut c = Command::new(cargo);
        c.args(["build", "--target", &triple]);
        c
    } else {
        rust_target_installed(PORTABLE_TARGET);
        println!("cargo:rerun-if-env-changed={TOOLCHAIN_DIR}");
        println!("cargo:rerun-if-env-changed={PYTHON}");
        let tools = portable_toolchain(
            &env::var_os(TOOLCHAIN_DIR)
                .map(PathBuf::from)
                .unwrap_or_else(|| target.join("portable-toolchain")),
        );
        let bin = tools.join("venv").join("bin");
        let path = env::join_paths(
            std::iter::once(bin.clone())
                .chain(env::split_paths(&env::var_os("PATH").unwrap_or_default())),
        )
        .expect("PATH");
        let mut c = Command::new(bin.join("cargo-zigbuild"));
        c.arg("build")
            .arg("--target")
            .arg(format!("{PORTABLE_TARGET}.{PORTABLE_GLIBC}"))
            // zig is found as `python3 -m ziglang` in the tools' venv; its caches and
            // cargo-zigbuild's wrapper scripts stay in the tools' folder.
            .env("PATH", path)
            .env("XDG_CACHE_HOME", tools.join("cache"))
            .env("ZIG_GLOBAL_CACHE_DIR", tools.join("cache").join("zig"))
            // Baseline x86-64 code: no flags of the outer build (e.g. target-cpu=native)
            // from the environment or a Cargo config.
            .env("CARGO_ENCODED_RUSTFLAGS", "")
            .env_remove("RUSTFLAGS");
        c
    };
    cmd.current_dir(root)
        .args([
            "--lib",
            "--profile",
            FMU_PROFILE,
            "--locked",
            "--offline",
            "--manifest-path",
        ])
        .arg(root.join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&nested)
        .env(GUARD, "1")
        .env_remove("CARGO_TARGET_DIR")
        .env_remove("CARGO_BUILD_BUILD_DIR")
        .env_remove("CARGO_BUILD_TARGET_DIR")
        .env_remove("RUSTC_WORKSPACE_WRAPPER");
    let what = if native {
        format!("native `cargo build --lib --profile {FMU_PROFILE} --target {triple}`")
    } else {
        format!("portable `cargo-zigbuild build --lib --profile {FMU_PROFILE} --target {PORTABLE_TARGET}.{PORTABLE_GLIBC}`")
    };
    let status = cmd
        .status()
        .unwrap_or_else(|e| panic!("cannot run the {what} for the FMU binary: {e}"));
    if !status.success() {
        panic!("the {what} for the FMU binary failed ({status})");
    }
    let library = nested.join(&triple).join(FMU_PROFILE).join(file);
    if !library.is_file() {
        panic!("the nested build did not produce {}", library.display());
    }
    Binary {
        library,
        platform,
        extension,
        target: triple,
        native,
    }
}

/// FMI 2.0 platform folder, Cargo's file name of the cdylib and the extension in the archive.
fn fmi_platform(triple: &str) -> (&'static str, &'static str, &'static str) {
    let (arch, os) = (triple.split('-').next().unwrap_or(""), triple);
    let x64 = arch == "x86_64";
    if os.contains("-linux-") && (x64 || arch == "i686") {
        (
            if x64 { "linux64" } else { "linux32" },
            "libtowed_system.so",
            "so",
        )
    } else if os.contains("-apple-darwin") {
        // FMI 2.0 names darwin64 only; importers use it for arm64 too.
        ("darwin64", "libtowed_system.dylib", "dylib")
    } else if os.contains("-windows-") && (x64 || arch == "i686") {
        (
            if x64 { "win64" } else { "win32" },
            "towed_system.dll",
            "dll",
        )
    } else {
        panic!("FMI 2.0 names no binaries folder for the target {triple}")
    }
}

/// Panics with the command to run when the Rust standard library for `triple` is missing
/// (it is there when `triple` is the host's; `rustup target add` otherwise).
fn rust_target_installed(triple: &str) {
    let rustc = env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let sysroot = Command::new(&rustc)
        .args(["--print", "sysroot"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim()));
    let lib = |s: &Path| s.join("lib").join("rustlib").join(triple).join("lib");
    if sysroot.as_deref().is_some_and(|s| lib(s).is_dir()) {
        return;
    }
    let added = Command::new("rustup")
        .args(["target", "add", triple])
        .status()
        .is_ok_and(|s| s.success());
    if !added {
        panic!(
            "the portable FMU binary is built for {triple}, whose Rust standard library is not \
             installed: run `rustup target add {triple}` (or set {NATIVE}=1 for a native build)"
        );
    }
}

/// The portable toolchain (ziglang and cargo-zigbuild from the Python package index) in a
/// venv under `dir`: reused when its stamp names the pinned versions, installed otherwise.
/// Returns `dir`. Panics with what to run when it cannot be installed.
fn portable_toolchain(dir: &Path) -> PathBuf {
    let venv = dir.join("venv");
    let stamp = dir.join("installed");
    let want = TOOLCHAIN.join(" ");
    let zigbuild = venv.join("bin").join("cargo-zigbuild");
    if fs::read_to_string(&stamp).is_ok_and(|s| s.trim() == want) && zigbuild.is_file() {
        return dir.to_path_buf();
    }
    let fail = |why: String| -> ! {
        panic!(
            "cannot install the portable FMU toolchain ({want}) into {}: {why}\n\
             The FMU's binary is linked against glibc {PORTABLE_GLIBC} so that it loads on older \
             Linux systems; building it needs Python 3 with venv and pip (Debian/Ubuntu: \
             `apt-get install python3-venv`) and access to the Python package index. \
             Or set {NATIVE}=1 for a native build that needs this machine's glibc or newer.",
            venv.display()
        )
    };
    let _ = fs::remove_dir_all(dir);
    fs::create_dir_all(dir).unwrap_or_else(|e| fail(format!("cannot create the folder: {e}")));
    let python = env::var(PYTHON).unwrap_or_else(|_| "python3".into());
    let run = |cmd: &mut Command, what: &str| match cmd.output() {
        Ok(o) if o.status.success() => {}
        Ok(o) => fail(format!(
            "`{what}` failed ({}):\n{}{}",
            o.status,
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )),
        Err(e) => fail(format!("cannot run `{what}`: {e}")),
    };
    run(
        Command::new(&python).arg("-m").arg("venv").arg(&venv),
        &format!("{python} -m venv"),
    );
    run(
        Command::new(venv.join("bin").join("python"))
            .args([
                "-m",
                "pip",
                "install",
                "--disable-pip-version-check",
                "--no-input",
                "-q",
            ])
            .args(TOOLCHAIN),
        &format!("pip install {want}"),
    );
    if !zigbuild.is_file() {
        fail(format!("pip installed no {}", zigbuild.display()));
    }
    fs::write(&stamp, &want).unwrap_or_else(|e| fail(format!("cannot write the stamp: {e}")));
    // On stderr (cargo shows it with -vv or on failure): a cargo:warning would be replayed on
    // every later build until this script runs again.
    eprintln!(
        "installed the portable FMU toolchain ({want}) into {}",
        venv.display()
    );
    dir.to_path_buf()
}

/// Writes the archive to a temporary file and renames it into place.
fn package(fmu: &Path, xml: &str, bin: &Binary, doc: &str, stamp: &str) {
    use zip::write::SimpleFileOptions;
    let tmp = fmu.with_extension("fmu.tmp");
    if let Some(d) = fmu.parent() {
        fs::create_dir_all(d).unwrap_or_else(|e| panic!("cannot create {}: {e}", d.display()));
    }
    let so = &bin.library;
    let binary = fs::read(so).unwrap_or_else(|e| panic!("cannot read {}: {e}", so.display()));
    let entry = format!("binaries/{}/TowedSystem.{}", bin.platform, bin.extension);
    let file =
        fs::File::create(&tmp).unwrap_or_else(|e| panic!("cannot create {}: {e}", tmp.display()));
    let mut z = zip::ZipWriter::new(file);
    let opts = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let entries: [(&str, &[u8], u32); 3] = [
        ("modelDescription.xml", xml.as_bytes(), 0o644),
        (entry.as_str(), &binary, 0o755),
        ("documentation/index.html", doc.as_bytes(), 0o644),
    ];
    for (name, bytes, mode) in entries {
        z.start_file(name, opts.unix_permissions(mode))
            .unwrap_or_else(|e| panic!("zip {name}: {e}"));
        z.write_all(bytes)
            .unwrap_or_else(|e| panic!("zip {name}: {e}"));
    }
    z.set_comment(stamp.to_string());
    z.finish().unwrap_or_else(|e| panic!("zip: {e}"));
    fs::rename(&tmp, fmu)
        .unwrap_or_else(|e| panic!("cannot rename {} to {}: {e}", tmp.display(), fmu.display()));
}

// --- OSP-IS sidecar ------------------------------------------------------------------------
//
// libcosim reads `<modelName>_OspModelDescription.xml` from the folder of the .fmu (or of the
// system structure) to resolve `VariableGroupConnection`s; `write_osp_sidecar` writes it beside
// the archive, from the parsed description, and refuses (panics) when a variable it names is
// missing or has another causality or unit than the group needs.

/// One variable group of the sidecar: an OSP-IS element (`LinearMechanicalPort`, `Force`,
/// `LinearVelocity`, `Generic`), its name, its variables (name, causality, unit) and nested groups.
struct OspGroup {
    kind: &'static str,
    name: String,
    vars: Vec<(String, &'static str, &'static str)>,
    groups: Vec<OspGroup>,
}

fn osp_xyz(
    kind: &'static str,
    name: &str,
    causality: &'static str,
    unit: &'static str,
) -> OspGroup {
    OspGroup {
        kind,
        name: name.to_string(),
        vars: ["x", "y", "z"]
            .iter()
            .map(|c| (format!("{name}.{c}"), causality, unit))
            .collect(),
        groups: Vec::new(),
    }
}

/// The groups: the tow point as a linear mechanical port (the force the line exerts on the ship,
/// an output; the tow point's velocity, an input: their product is the power the line delivers
/// to the ship), the positions and the body's velocity, and every cable station of the description.
fn osp_groups(vars: &[Var]) -> Vec<OspGroup> {
    let stations = (0..)
        .take_while(|k| {
            vars.iter()
                .any(|v| v.name == format!("cable.station[{k}].x"))
        })
        .map(|k| osp_xyz("Generic", &format!("cable.station[{k}]"), "output", "m"))
        .collect::<Vec<_>>();
    let listed = stations.len() * 3;
    let all = vars
        .iter()
        .filter(|v| v.name.starts_with("cable.station["))
        .count();
    assert!(
        listed > 0 && listed == all,
        "{XML}: the cable stations must be cable.station[0..n].x/y/z ({all} variables, {listed} in groups)"
    );
    vec![
        OspGroup {
            kind: "LinearMechanicalPort",
            name: "towPoint".into(),
            vars: Vec::new(),
            groups: vec![
                osp_xyz("Force", "towPoint.force", "output", "N"),
                osp_xyz("LinearVelocity", "towPoint.velocity", "input", "m/s"),
            ],
        },
        osp_xyz("Generic", "towPoint.position", "output", "m"),
        osp_xyz("Generic", "body.position", "output", "m"),
        osp_xyz("LinearVelocity", "body.velocity", "output", "m/s"),
        OspGroup {
            kind: "Generic",
            name: "cable.station".into(),
            vars: Vec::new(),
            groups: stations,
        },
    ]
}

/// A `<Unit>` of the description: its name and the attributes of its `<BaseUnit>`.
type OspUnit = (String, Vec<(String, String)>);

/// Every `<Unit>` in the description's `UnitDefinitions`.
fn osp_units(text: &str) -> Result<Vec<OspUnit>, String> {
    let mut reader = Reader::from_str(text);
    let mut units: Vec<OspUnit> = Vec::new();
    loop {
        match reader.read_event().map_err(|e| e.to_string())? {
            Event::Start(e) | Event::Empty(e) => match e.name().as_ref() {
                b"Unit" => {
                    let a = attrs(&e)?;
                    units.push((get(&a, "name").ok_or("a Unit lacks name")?, Vec::new()));
                }
                b"BaseUnit" => {
                    let u = units.last_mut().ok_or("BaseUnit outside a Unit")?;
                    u.1 = attrs(&e)?;
                }
                _ => {}
            },
            Event::Eof => break,
            _ => {}
        }
    }
    Ok(units)
}

fn osp_check(group: &OspGroup, vars: &[Var], used: &mut BTreeSet<&'static str>) {
    for (name, causality, unit) in &group.vars {
        let v = vars
            .iter()
            .find(|v| &v.name == name)
            .unwrap_or_else(|| panic!("OSP group {}: {XML} has no variable {name}", group.name));
        assert!(
            v.causality == *causality && v.unit.as_deref() == Some(unit),
            "OSP group {}: {name} must be an {causality} in {unit} (is {} in {:?})",
            group.name,
            v.causality,
            v.unit
        );
        used.insert(unit);
    }
    for g in &group.groups {
        osp_check(g, vars, used);
    }
}

fn osp_write_group(s: &mut String, g: &OspGroup, depth: usize) {
    let pad = "    ".repeat(depth);
    let _ = writeln!(s, "{pad}<{} name=\"{}\">", g.kind, g.name);
    for sub in &g.groups {
        osp_write_group(s, sub, depth + 1);
    }
    for (name, _, unit) in &g.vars {
        let _ = writeln!(s, "{pad}    <Variable ref=\"{name}\" unit=\"{unit}\"/>");
    }
    let _ = writeln!(s, "{pad}</{}>", g.kind);
}

/// The sidecar's text: the units the groups use (SI exponents as in the description) and the groups.
fn osp_sidecar(text: &str, vars: &[Var]) -> String {
    let groups = osp_groups(vars);
    let mut used = BTreeSet::new();
    for g in &groups {
        osp_check(g, vars, &mut used);
    }
    let units = osp_units(text).unwrap_or_else(|e| panic!("{XML}: UnitDefinitions: {e}"));
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        s,
        "<!-- Generated by build.rs from {XML}. Do not edit.\n     towPoint: Force = the force the towline exerts ON THE SHIP at the tow point (output),\n     LinearVelocity = the tow point's velocity (input), earth frame X forward, Y up, Z lateral;\n     force . velocity = the power the towline delivers to the ship (negative while towing). -->"
    );
    let _ = writeln!(
        s,
        "<OspModelDescription xmlns=\"http://opensimulationplatform.com/MSMI/OSPModelDescription\" version=\"0.1\">"
    );
    let _ = writeln!(s, "    <UnitDefinitions>");
    for unit in &used {
        let (_, base) = units
            .iter()
            .find(|(n, _)| n == unit)
            .unwrap_or_else(|| panic!("{XML}: unit {unit} is not in UnitDefinitions"));
        let _ = writeln!(s, "        <Unit name=\"{unit}\">");
        let mut line = String::from("            <BaseUnit");
        for (k, default) in [
            ("kg", "0"),
            ("m", "0"),
            ("s", "0"),
            ("A", "0"),
            ("K", "0"),
            ("mol", "0"),
            ("cd", "0"),
            ("rad", "0"),
            ("factor", "1"),
            ("offset", "0"),
        ] {
            let value = get(base, k).unwrap_or_else(|| default.to_string());
            let _ = write!(line, " {k}=\"{value}\"");
        }
        let _ = writeln!(s, "{line}/>");
        let _ = writeln!(s, "        </Unit>");
    }
    let _ = writeln!(s, "    </UnitDefinitions>");
    let _ = writeln!(s, "    <VariableGroups>");
    for g in &groups {
        osp_write_group(&mut s, g, 2);
    }
    let _ = writeln!(s, "    </VariableGroups>");
    let _ = writeln!(s, "</OspModelDescription>");
    s
}

/// The `modelName` attribute of the root element: libcosim names the sidecar after it.
fn osp_model_name(text: &str) -> Option<String> {
    let mut reader = Reader::from_str(text);
    loop {
        match reader.read_event().ok()? {
            Event::Start(e) | Event::Empty(e) if e.name().as_ref() == b"fmiModelDescription" => {
                return get(&attrs(&e).ok()?, "modelName");
            }
            Event::Eof => return None,
            _ => {}
        }
    }
}

/// Writes `fmu/<modelName>_OspModelDescription.xml` when its text changes, dated before this
/// run started (as the archive) so that cargo's rerun check does not see it as a change; a
/// deleted or hand-edited sidecar makes cargo rerun this script, which writes it again.
fn write_osp_sidecar(root: &Path, text: &str, vars: &[Var], started: SystemTime) {
    let model = osp_model_name(text).unwrap_or_else(|| panic!("{XML}: no modelName"));
    let rel = format!("fmu/{model}_OspModelDescription.xml");
    let path = root.join(&rel);
    println!("cargo:rerun-if-changed={rel}");
    let xml = osp_sidecar(text, vars);
    if fs::read(&path)
        .map(|old| old == xml.as_bytes())
        .unwrap_or(false)
    {
        return;
    }
    if let Some(d) = path.parent() {
        fs::create_dir_all(d).unwrap_or_else(|e| panic!("cannot create {}: {e}", d.display()));
    }
    fs::write(&path, xml.as_bytes())
        .unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
    let earlier = started
        .checked_sub(Duration::from_secs(2))
        .unwrap_or(started);
    if let Ok(f) = fs::File::options().write(true).open(&path) {
        let _ = f.set_modified(earlier);
    }
}
