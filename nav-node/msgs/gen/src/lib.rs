//! Generates `nav-node/msgs/include/nav_msgs.h` from the nav-msgs Rust types.
//!
//! cbindgen turns the `#[repr(C)]` structs and numeric constants into C; this crate adds what
//! cbindgen cannot: the service and type names as string macros (from the Rust constants, so
//! they cannot drift) and `_Static_assert`s on every struct's size and every field's offset,
//! computed by the Rust compiler with `offset_of!`. A C consumer whose compiler lays the structs
//! out differently fails to compile instead of reading garbage.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use nav_msgs::*;

/// Path of the committed header, relative to the nav-msgs crate.
pub const HEADER_PATH: &str = "include/nav_msgs.h";

/// The nav-msgs crate directory.
pub fn msgs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("gen sits inside nav-msgs")
        .to_owned()
}

/// One struct's layout as the Rust compiler sees it.
pub struct StructLayout {
    /// Rust name.
    pub rust: &'static str,
    /// C name.
    pub c: &'static str,
    /// `size_of`.
    pub size: usize,
    /// `align_of`.
    pub align: usize,
    /// (field, offset).
    pub fields: Vec<(&'static str, usize)>,
}

macro_rules! layout {
    ($t:ident => $c:literal { $($f:ident),* $(,)? }) => {
        StructLayout {
            rust: stringify!($t),
            c: $c,
            size: core::mem::size_of::<$t>(),
            align: core::mem::align_of::<$t>(),
            fields: vec![$((stringify!($f), core::mem::offset_of!($t, $f))),*],
        }
    };
}

/// Layouts of every exported struct. Every field must be listed: a test checks this against
/// the source, so a new field cannot slip out of the static asserts.
pub fn layouts() -> Vec<StructLayout> {
    vec![
        layout!(ImagePlane => "NavImagePlane" { offset, width, height, stride, format, reserved }),
        layout!(FrameHeader => "NavFrameHeader" {
            layout_version, flags, seq, t_ns, rgb, depth, fx, fy, cx, cy, payload_len, reserved
        }),
        layout!(PoseEstimate => "NavPoseEstimate" {
            layout_version, mode, seq, t_ns, publish_time_ns, age_ns, flags, recompute_count,
            consecutive_rejects, reject_reason, r, q, t, orth_residual, det_r, latency_us, model_id,
            covariance, refine_status, refine_iterations, depth_inliers, edge_inliers
        }),
        layout!(NodeHealth => "NavNodeHealth" {
            layout_version, mode, publish_time_ns, uptime_ns, flags, reserved, frames_in, poses_out,
            frames_rejected, rejected_by_reason, gate_rejects, recomputes, deadline_misses,
            skipped_frames, last_seq, last_t_ns, input_age_ns, latency_p50_us, latency_p99_us,
            latency_max_us, reserved2, model_id, refined, refine_failures_by_reason
        }),
        layout!(CommandRequest => "NavCommandRequest" { layout_version, command, request_id }),
        layout!(CommandResponse => "NavCommandResponse" { layout_version, status, request_id, health }),
    ]
}

/// String constants exported as macros.
pub fn string_macros() -> Vec<(&'static str, &'static str)> {
    vec![
        ("NAV_FRAMES_SERVICE", NAV_FRAMES_SERVICE),
        ("NAV_POSE_SERVICE", NAV_POSE_SERVICE),
        ("NAV_HEALTH_SERVICE", NAV_HEALTH_SERVICE),
        ("NAV_COMMAND_SERVICE", NAV_COMMAND_SERVICE),
        ("NAV_FRAME_HEADER_TYPE_NAME", NAV_FRAME_HEADER_TYPE_NAME),
        ("NAV_FRAME_PAYLOAD_TYPE_NAME", NAV_FRAME_PAYLOAD_TYPE_NAME),
        ("NAV_POSE_TYPE_NAME", NAV_POSE_TYPE_NAME),
        ("NAV_HEALTH_TYPE_NAME", NAV_HEALTH_TYPE_NAME),
        (
            "NAV_COMMAND_REQUEST_TYPE_NAME",
            NAV_COMMAND_REQUEST_TYPE_NAME,
        ),
        (
            "NAV_COMMAND_RESPONSE_TYPE_NAME",
            NAV_COMMAND_RESPONSE_TYPE_NAME,
        ),
    ]
}

/// A C function naming the codes of one table (the same names the feeder writes).
fn name_function(t: &mut String, func: &str, arg: &str, codes: &[(u64, &str)]) {
    writeln!(t, "static inline const char *{func}({arg} code) {{").unwrap();
    t.push_str("    switch (code) {\n");
    for (code, name) in codes {
        writeln!(t, "    case {code}: return \"{name}\";").unwrap();
    }
    t.push_str("    default: return \"unknown\";\n    }\n}\n");
}

/// One code table for the header: the C function, its argument type, the codes with their names.
pub type CodeTable = (&'static str, &'static str, Vec<(u64, &'static str)>);

/// The code tables of `nav_msgs::codes`.
pub fn code_tables() -> Vec<CodeTable> {
    use nav_msgs::codes::{Mode, RefineStatus, RejectReason, Stage};
    vec![
        (
            "nav_mode_name",
            "uint32_t",
            Mode::ALL
                .iter()
                .map(|c| (u64::from(c.code()), c.name()))
                .collect(),
        ),
        (
            "nav_reject_name",
            "uint32_t",
            RejectReason::ALL
                .iter()
                .map(|c| (u64::from(c.code()), c.name()))
                .collect(),
        ),
        (
            "nav_refine_name",
            "uint32_t",
            RefineStatus::ALL
                .iter()
                .map(|c| (u64::from(c.code()), c.name()))
                .collect(),
        ),
        (
            "nav_stage_name",
            "size_t",
            Stage::ALL
                .iter()
                .map(|c| (c.code() as u64, c.name()))
                .collect(),
        ),
    ]
}

fn trailer() -> String {
    let mut t = String::new();
    t.push_str("/* Names of the codes (NAV_MODE_*, NAV_REJECT_*, NAV_REFINE_*, NAV_STAGE_*) as poses.csv, the\n * run MCAP and the HIL report write them, from the tables of nav_msgs::codes; \"unknown\" past\n * the known ones. */\n");
    for (func, arg, codes) in code_tables() {
        name_function(&mut t, func, arg, &codes);
    }
    t.push('\n');
    t.push_str("/* Service and iceoryx2 type names (string constants of nav-msgs). */\n");
    for (name, value) in string_macros() {
        writeln!(t, "#define {name} \"{value}\"").unwrap();
    }
    t.push_str("\n/* Layout checks: sizes, alignments and offsets as the Rust compiler laid them out. */\n");
    t.push_str("#if defined(__cplusplus)\n#define NAV_STATIC_ASSERT static_assert\n#define NAV_ALIGNOF alignof\n#else\n#define NAV_STATIC_ASSERT _Static_assert\n#define NAV_ALIGNOF _Alignof\n#endif\n");
    for l in layouts() {
        writeln!(
            t,
            "NAV_STATIC_ASSERT(sizeof({}) == {}, \"size of {}\");",
            l.c, l.size, l.c
        )
        .unwrap();
        writeln!(
            t,
            "NAV_STATIC_ASSERT(NAV_ALIGNOF({}) == {}, \"alignment of {}\");",
            l.c, l.align, l.c
        )
        .unwrap();
        for (f, off) in &l.fields {
            writeln!(
                t,
                "NAV_STATIC_ASSERT(offsetof({}, {f}) == {off}, \"offset of {}.{f}\");",
                l.c, l.c
            )
            .unwrap();
        }
    }
    t
}

/// The header text.
pub fn generate() -> anyhow::Result<String> {
    let src = msgs_dir().join("src/lib.rs");
    let mut builder = cbindgen::Builder::new()
        .with_src(&src)
        .with_language(cbindgen::Language::C)
        .with_style(cbindgen::Style::Both)
        .with_include_guard("NAV_MSGS_H")
        .with_sys_include("stddef.h")
        .with_sys_include("stdint.h")
        .with_sys_include("stdbool.h")
        .with_no_includes()
        .with_documentation(true)
        .with_header(
            "/* nav_msgs.h: wire contract of nav-node (iceoryx2 payloads, service and type names).\n\
             * Generated from nav-node/msgs/src/lib.rs by `cargo run -p nav-msgs-gen`; do not edit.\n\
             * C11; C++ through the same declarations. Units and conventions: see nav-msgs. */",
        )
        .with_trailer(trailer());
    for l in layouts() {
        builder = builder.rename_item(l.rust, l.c).include_item(l.rust);
    }
    for (name, _) in string_macros() {
        builder = builder.exclude_item(name);
    }
    let mut out = Vec::new();
    builder.generate()?.write(&mut out);
    Ok(String::from_utf8(out)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The header names every code of every table as the feeder does, and nothing else.
    #[test]
    fn the_header_names_every_code_from_the_tables() {
        let h = trailer();
        for (func, _, codes) in code_tables() {
            let body = &h[h.find(&format!("*{func}(")).expect(func)..];
            let body = &body[..body.find("default:").expect("a default")];
            assert_eq!(body.matches("case ").count(), codes.len(), "{func}");
            for (code, name) in codes {
                assert!(
                    body.contains(&format!("case {code}: return \"{name}\";")),
                    "{func} {code}"
                );
            }
        }
        assert!(h.contains("case 7: return \"degenerate\";"));
    }

    /// Field names of every `pub struct` in the nav-msgs source.
    fn source_fields() -> Vec<(String, Vec<String>)> {
        let src = std::fs::read_to_string(msgs_dir().join("src/lib.rs")).unwrap();
        let file = syn::parse_file(&src).unwrap();
        file.items
            .iter()
            .filter_map(|i| match i {
                syn::Item::Struct(s) => Some((
                    s.ident.to_string(),
                    s.fields
                        .iter()
                        .map(|f| f.ident.as_ref().unwrap().to_string())
                        .collect(),
                )),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn every_struct_and_field_is_asserted() {
        let layouts = layouts();
        for (name, fields) in source_fields() {
            let l = layouts
                .iter()
                .find(|l| l.rust == name)
                .unwrap_or_else(|| panic!("struct {name} has no layout entry in nav-msgs-gen"));
            let listed: Vec<&str> = l.fields.iter().map(|(f, _)| *f).collect();
            assert_eq!(listed, fields, "fields of {name}");
        }
    }

    #[test]
    fn committed_header_is_up_to_date() {
        let committed = std::fs::read_to_string(msgs_dir().join(HEADER_PATH))
            .expect("nav-node/msgs/include/nav_msgs.h is committed");
        let fresh = generate().unwrap();
        assert!(
            committed == fresh,
            "nav_msgs.h is stale: run `cargo run -p nav-msgs-gen` and commit the result"
        );
    }

    #[test]
    fn header_compiles_as_c11_and_its_asserts_hold() {
        let dir = tempfile_dir();
        let c = dir.join("check.c");
        std::fs::write(
            &c,
            "#include \"nav_msgs.h\"\n#include <string.h>\n\
             int nav_check(void) { NavPoseEstimate p; memset(&p, 0, sizeof p);\n\
             return (int)strlen(NAV_POSE_SERVICE) + (int)strlen(NAV_POSE_TYPE_NAME) + (int)p.seq\n\
             + (int)sizeof(NavFrameHeader) + NAV_STAGE_TOTAL + (int)strlen(NAV_FRAMES_SERVICE)\n\
             + (int)strlen(NAV_HEALTH_SERVICE) + (int)strlen(NAV_HEALTH_TYPE_NAME); }\n",
        )
        .unwrap();
        let out = std::process::Command::new("gcc")
            .args([
                "-std=c11",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
                "-c",
                "-o",
            ])
            .arg(dir.join("check.o"))
            .arg("-I")
            .arg(msgs_dir().join("include"))
            .arg(&c)
            .output()
            .expect("gcc runs (the C header check needs gcc)");
        assert!(
            out.status.success(),
            "gcc failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }

    fn tempfile_dir() -> PathBuf {
        let d = std::env::temp_dir().join(format!("nav-msgs-gen-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
