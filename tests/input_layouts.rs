//! Every input layout and encoding converts to the same arm angles.
use armcomfort_e2e::*;

fn run(args: &[&str]) -> Run {
    run_bin(env!("CARGO_BIN_EXE_armcomfort"), args)
}
use std::path::{Path, PathBuf};

fn angles(out: &Path) -> Vec<Vec<f64>> {
    let f = read_mcap(out);
    f.channels["/arm/joint_angles"]
        .decoded()
        .iter()
        .map(|m| joints(m, "angle").values().copied().collect())
        .collect()
}

/// `convert INPUT -o OUT --force`, which must succeed; its stdout (the summary).
pub(crate) fn convert_ok(input: &Path, out: &Path) -> String {
    let r = run(&[
        "convert",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(r.status, 0, "{}: {}{}", input.display(), r.stdout, r.stderr);
    r.stdout
}

fn import(d: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let p = d.join(name);
    let src = test_data("pyomeca_markers_analogs_box_transfer.c3d");
    let mut args = vec!["import", src.to_str().unwrap(), "-o", p.to_str().unwrap()];
    args.extend_from_slice(extra);
    let r = run(&args);
    assert_eq!(r.status, 0, "{}", r.stderr);
    p
}

#[test]
fn protobuf_json_compressed_uncompressed_unchunked_summaryless_and_unordered_inputs_give_the_same_angles()
 {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let reference = d.join("ref.mcap");
    convert_ok(&sample("box_transfer.mcap"), &reference);
    let want = angles(&reference);
    assert_eq!(want.len(), 580);

    let json = import(d, "json.mcap", &["--json"]);
    let f = read_mcap(&json);
    assert_eq!(f.channels["/markers"].message_encoding, "json");
    assert_eq!(f.channels["/markers"].schema_encoding, "jsonschema");
    let mut inputs = vec![
        json,
        import(d, "lz4.mcap", &["--compression", "lz4"]),
        import(d, "none.mcap", &["--compression", "none"]),
        import(d, "zstd.mcap", &["--compression", "zstd"]),
    ];
    let keep = |_: usize, _: &str, t: u64, data: &[u8]| Some((t, data.to_vec()));
    for (name, layout) in [
        (
            "unchunked.mcap",
            Layout {
                compression: None,
                chunked: false,
                summary: true,
            },
        ),
        (
            "nosummary.mcap",
            Layout {
                compression: Some(mcap::Compression::Zstd),
                chunked: true,
                summary: false,
            },
        ),
        (
            "unchunked_nosummary.mcap",
            Layout {
                compression: None,
                chunked: false,
                summary: false,
            },
        ),
    ] {
        let p = d.join(name);
        rewrite(&sample("box_transfer.mcap"), &p, layout, keep);
        inputs.push(p);
    }
    // Out of log-time order: neighbouring frames swapped in pairs, with and without an index.
    for (name, layout) in [
        (
            "swapped.mcap",
            Layout {
                compression: Some(mcap::Compression::Lz4),
                chunked: true,
                summary: true,
            },
        ),
        (
            "swapped_nosummary.mcap",
            Layout {
                compression: None,
                chunked: false,
                summary: false,
            },
        ),
    ] {
        let src = read_mcap(&sample("box_transfer.mcap"));
        let msgs = &src.channels["/markers"].messages;
        let p = d.join(name);
        rewrite(&sample("box_transfer.mcap"), &p, layout, |k, _, _, _| {
            let j = if k % 2 == 0 {
                (k + 1).min(msgs.len() - 1)
            } else {
                k - 1
            };
            Some((msgs[j].log_time, msgs[j].data.clone()))
        });
        let order: Vec<u64> = read_mcap(&p).channels["/markers"]
            .messages
            .iter()
            .map(|m| m.log_time)
            .collect();
        assert!(
            order.windows(2).any(|w| w[1] < w[0]),
            "{name} is really out of order"
        );
        inputs.push(p);
    }
    for input in &inputs {
        let out = d.join(format!(
            "out_{}",
            input.file_name().unwrap().to_str().unwrap()
        ));
        convert_ok(input, &out);
        let got = angles(&out);
        assert_eq!(got.len(), want.len(), "{}", input.display());
        for (a, b) in got.iter().zip(&want) {
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-9, "{}: {x} vs {y}", input.display());
            }
        }
    }
}
