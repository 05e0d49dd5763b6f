//! Build script of the TowedSystem FMU.
//!
//! 1. Reads `modelDescription/modelDescription.xml` (the single source of truth for the
//!    interface), checks it, and generates `$OUT_DIR/vars.rs`: the GUID, one value-reference
//!    constant per variable and the variable table (`src/fmi2/vars.rs` includes it).
//! 2. Unless `TOWED_SYSTEM_NESTED` (recursion guard) or `TOWED_SYSTEM_SKIP_FMU` (for
//!    `cargo check`, clippy, IDEs) is set: runs a nested `cargo build --lib --release` of this
//!    package in a separate target directory and packages `fmu/TowedSystem.fmu`
//!    (modelDescription.xml with the GUID filled in, binaries/linux64/TowedSystem.so,
//!    documentation/index.html). The old archive is deleted first, so a failed build never
//!    leaves a stale one behind. The archive's zip comment records a hash of every input;
//!    a run with the skip variable deletes an archive whose hash no longer matches.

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
        if archive_stamp(&root.join(FMU)).is_some_and(|s| s != stamp) {
            let _ = fs::remove_file(root.join(FMU));
        }
        return;
    }
    // A deleted archive is rebuilt: the path is missing, so cargo reruns this script.
    println!("cargo:rerun-if-changed={FMU}");

    let fmu = root.join(FMU);
    let _ = fs::remove_file(&fmu);
    let so = nested_build(&root, &out);
    let xml = text.replace("@GUID@", &guid);
    let doc =
        fs::read_to_string(root.join(DOC)).unwrap_or_else(|e| panic!("cannot read {DOC}: {e}"));
    let doc = doc.replace("<!-- VARIABLES -->", &variables_html(&vars));
    package(&fmu, &xml, &so, &doc, &stamp);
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
            "    Variable {{ name: {:?}, vr: {}, ty: VarType::{}, causality: Causality::{causality}, variability: Variability::{variability}, start: {}, min: {}, max: {} }},",
            v.name,
            v.vr,
            v.ty,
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

/// Builds the release cdylib in its own target directory and returns the path of the .so.
fn nested_build(root: &Path, out_dir: &Path) -> PathBuf {
    // OUT_DIR = <target>/[<triple>/]<profile>/build/<pkg>-<hash>/out: put the nested target
    // directory next to the outer profile directories.
    let target = out_dir
        .ancestors()
        .nth(4)
        .map(Path::to_path_buf)
        .unwrap_or_else(|| root.join("target"));
    let nested = target.join("fmu-nested");
    let cargo = env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(root)
        .args([
            "build",
            "--lib",
            "--release",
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
    let status = cmd
        .status()
        .unwrap_or_else(|e| panic!("cannot run the nested cargo build: {e}"));
    if !status.success() {
        panic!("the nested `cargo build --lib --release` for the FMU binary failed ({status})");
    }
    let so = nested.join("release").join("libtowed_system.so");
    if !so.is_file() {
        panic!("the nested build did not produce {}", so.display());
    }
    so
}

/// Writes the archive to a temporary file and renames it into place.
fn package(fmu: &Path, xml: &str, so: &Path, doc: &str, stamp: &str) {
    use zip::write::SimpleFileOptions;
    let tmp = fmu.with_extension("fmu.tmp");
    if let Some(d) = fmu.parent() {
        fs::create_dir_all(d).unwrap_or_else(|e| panic!("cannot create {}: {e}", d.display()));
    }
    let binary = fs::read(so).unwrap_or_else(|e| panic!("cannot read {}: {e}", so.display()));
    let file =
        fs::File::create(&tmp).unwrap_or_else(|e| panic!("cannot create {}: {e}", tmp.display()));
    let mut z = zip::ZipWriter::new(file);
    let opts = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let entries: [(&str, &[u8], u32); 3] = [
        ("modelDescription.xml", xml.as_bytes(), 0o644),
        ("binaries/linux64/TowedSystem.so", &binary, 0o755),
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
