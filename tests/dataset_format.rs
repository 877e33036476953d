//! The `wbv-dataset/1` contract (`shared/DATASET_FORMAT.md`): what the
//! reader accepts, one test per kind of violation it must report (naming the
//! file, the line where there is one, and what was expected), write/read
//! round trips, and properties: `read` never panics on arbitrary input.

mod dataset_support;

use biodyn::dataset::{read, read_manifest, write, DatasetError, WriteOptions};
use dataset_support::{replace_once, synthetic, write_text_dataset, CSV, MANIFEST};
use proptest::prelude::*;
use serde_json::Value;
use std::path::Path;

/// A temp dir holding the valid text dataset, with `manifest.json` replaced.
fn with_manifest(text: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    write_text_dataset(dir.path());
    std::fs::write(dir.path().join("manifest.json"), text).unwrap();
    dir
}

/// A temp dir holding the valid text dataset, with `S01_T01.csv` replaced.
fn with_csv(text: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    write_text_dataset(dir.path());
    std::fs::write(dir.path().join("S01_T01.csv"), text).unwrap();
    dir
}

/// The error `read` gives for `dir` (the test fails when it succeeds).
fn read_err(dir: &Path) -> DatasetError {
    match read(dir) {
        Ok(_) => panic!("{} was accepted", dir.display()),
        Err(e) => e,
    }
}

/// Asserts that `err`'s message starts with `file:line:` (or `file:` when
/// `line` is `None`) and contains every one of `expected`.
fn assert_message(err: &DatasetError, file: &Path, line: Option<u64>, expected: &[&str]) {
    let msg = err.to_string();
    let prefix = match line {
        Some(l) => format!("{}:{l}:", file.display()),
        None => format!("{}: ", file.display()),
    };
    assert!(
        msg.starts_with(&prefix),
        "{msg:?} should start with {prefix:?}"
    );
    for e in expected {
        assert!(msg.contains(e), "{msg:?} should contain {e:?}");
    }
}

fn manifest_err(text: &str, line: Option<u64>, expected: &[&str]) {
    let dir = with_manifest(text);
    let err = read_err(dir.path());
    assert_message(&err, &dir.path().join("manifest.json"), line, expected);
}

fn csv_err(text: &str, line: u64, expected: &[&str]) {
    let dir = with_csv(text);
    let err = read_err(dir.path());
    assert!(
        matches!(err, DatasetError::Csv { line: l, .. } if l == line),
        "{err}"
    );
    assert_message(&err, &dir.path().join("S01_T01.csv"), Some(line), expected);
}

// ---- what is accepted ----

#[test]
fn valid_text_dataset_reads_with_the_written_numbers() {
    let dir = tempfile::tempdir().unwrap();
    write_text_dataset(dir.path());
    let ds = read(dir.path()).unwrap();
    let m = &ds.manifest;
    assert_eq!(m.name, "bump40");
    assert_eq!(m.filtered, None);
    assert_eq!(m.excitation.kind, "speed-bump");
    assert_eq!(m.excitation.fields["speed_kmh"], 40.0);
    assert_eq!(m.extra["lab"], "kept", "unknown top-level fields are kept");
    assert_eq!(m.subjects[0].age_years, Some(25.0));
    assert_eq!(m.subjects[0].segments_kg.as_ref().unwrap()["head"], 6.16);
    assert_eq!(m.subjects[1].height_cm, None);
    assert_eq!(ds.trials.len(), 2);
    let t = &ds.trials[0];
    assert_eq!((t.subject.as_str(), t.trial, t.t0_s), ("S01", 1, 0.0));
    assert_eq!(t.channels[0], [0.0123, 0.0131, 0.0140, 0.0152, 0.0161]);
    assert_eq!(t.channels[2][4], 0.0085);
    assert_eq!(ds.trials[1].subject, "S02");
    assert_eq!(ds.trials[1].t0_s, 2.5);
    assert_eq!(read_manifest(dir.path()).unwrap(), ds.manifest);
}

#[test]
fn trailing_empty_line_and_crlf_are_accepted() {
    let dir = with_csv(&format!("{CSV}\n"));
    assert_eq!(read(dir.path()).unwrap().trials[0].channels[0].len(), 5);
    let dir = with_csv(&CSV.replace('\n', "\r\n"));
    assert_eq!(read(dir.path()).unwrap().trials[0].channels[1][1], -0.0038);
}

#[test]
fn description_may_be_absent_and_filtered_may_be_an_object() {
    let text = replace_once(
        MANIFEST,
        "  \"description\": \"two trials for the reader tests\",\n",
        "",
    );
    let text = replace_once(
        &text,
        "\"filtered\": null",
        r#""filtered": {"kind": "butterworth-lowpass", "order": 2, "cutoff_hz": 15.0, "zero_phase": true}"#,
    );
    let dir = with_manifest(&text);
    let m = read(dir.path()).unwrap().manifest;
    assert_eq!(m.description, None);
    assert_eq!(m.filtered.unwrap()["cutoff_hz"], 15.0);
}

// ---- manifest violations ----

#[test]
fn manifest_missing_is_reported_with_its_path() {
    let dir = tempfile::tempdir().unwrap();
    let err = read_err(dir.path());
    assert!(matches!(err, DatasetError::Io { .. }));
    assert_message(
        &err,
        &dir.path().join("manifest.json"),
        None,
        &["cannot read"],
    );
}

#[test]
fn manifest_not_json_names_the_line() {
    // The comma after `units` is missing: serde_json stops at the next key.
    let text = replace_once(MANIFEST, "\"units\": \"m/s^2\",", "\"units\": \"m/s^2\"");
    manifest_err(&text, Some(7), &["expected `,` or `}`"]);
}

#[test]
fn manifest_missing_required_field_is_an_error() {
    let full: Value = serde_json::from_str(MANIFEST).unwrap();
    for field in [
        "format",
        "name",
        "sample_rate_hz",
        "units",
        "input",
        "channels",
        "excitation",
        "filtered",
        "subjects",
        "trials",
    ] {
        let mut v = full.clone();
        v.as_object_mut().unwrap().remove(field);
        let text = serde_json::to_string_pretty(&v).unwrap();
        // serde_json reports a missing field at the object's closing brace.
        let last_line = text.lines().count() as u64;
        manifest_err(
            &text,
            Some(last_line),
            &[&format!("missing field `{field}`")],
        );
    }
}

#[test]
fn manifest_missing_filtered_is_not_taken_as_null() {
    let text = replace_once(MANIFEST, "  \"filtered\": null,\n", "");
    manifest_err(&text, Some(20), &["missing field `filtered`"]);
}

#[test]
fn manifest_wrong_type_names_the_line() {
    let text = replace_once(
        MANIFEST,
        "\"trial\": 1, \"file\": \"S02",
        "\"trial\": \"one\", \"file\": \"S02",
    );
    manifest_err(
        &text,
        Some(19),
        &["invalid type: string \"one\"", "expected u32"],
    );
    let text = replace_once(MANIFEST, "\"mass_kg\": 62.5", "\"mass_kg\": \"heavy\"");
    manifest_err(&text, Some(15), &["expected f64"]);
    let text = replace_once(
        MANIFEST,
        "\"sample_rate_hz\": 1000.0",
        "\"sample_rate_hz\": [1000]",
    );
    manifest_err(&text, Some(5), &["expected f64"]);
}

#[test]
fn manifest_duplicate_key_is_an_error() {
    let text = replace_once(
        MANIFEST,
        "  \"lab\": \"kept\",\n",
        "  \"units\": \"m/s^2\",\n",
    );
    manifest_err(&text, Some(11), &["duplicate field `units`"]);
}

#[test]
fn unknown_format_is_an_error() {
    let text = replace_once(MANIFEST, "wbv-dataset/1", "wbv-dataset/2");
    manifest_err(
        &text,
        None,
        &[
            "`format`",
            "\"wbv-dataset/2\"",
            "expected \"wbv-dataset/1\"",
        ],
    );
}

#[test]
fn bad_name_pattern_is_an_error() {
    let text = replace_once(MANIFEST, "\"bump40\"", "\"Bump 40\"");
    manifest_err(&text, None, &["`name`", "\"Bump 40\"", "[a-z0-9._-]+"]);
}

#[test]
fn non_positive_sample_rate_is_an_error() {
    for rate in ["0.0", "-1000"] {
        let text = replace_once(MANIFEST, "1000.0", rate);
        manifest_err(&text, None, &["`sample_rate_hz`", "expected a number > 0"]);
    }
}

#[test]
fn units_other_than_m_per_s2_are_an_error() {
    let text = replace_once(MANIFEST, "\"m/s^2\"", "\"g\"");
    manifest_err(&text, None, &["`units`", "\"g\"", "expected \"m/s^2\""]);
}

#[test]
fn input_not_among_channels_is_an_error() {
    let text = replace_once(MANIFEST, "\"input\": \"seat\"", "\"input\": \"floor\"");
    manifest_err(
        &text,
        None,
        &[
            "`input`",
            "\"floor\"",
            "expected one of channels (seat, trunk, head)",
        ],
    );
}

#[test]
fn repeated_or_unwritable_channel_names_are_an_error() {
    let text = replace_once(
        MANIFEST,
        "\"seat\", \"trunk\", \"head\"",
        "\"seat\", \"head\", \"head\"",
    );
    manifest_err(&text, None, &["`channels[2]`", "appears twice"]);
    let text = replace_once(
        MANIFEST,
        "\"seat\", \"trunk\", \"head\"",
        "\"seat\", \"a,b\"",
    );
    manifest_err(&text, None, &["`channels[1]`", "without commas"]);
    let text = replace_once(MANIFEST, "\"seat\", \"trunk\", \"head\"", "");
    manifest_err(
        &text,
        None,
        &["`channels`", "expected at least one channel"],
    );
}

#[test]
fn unknown_excitation_kind_is_an_error() {
    let text = replace_once(MANIFEST, "\"speed-bump\"", "\"pothole\"");
    manifest_err(
        &text,
        None,
        &[
            "`excitation.kind`",
            "\"pothole\"",
            "speed-bump, road, sine, sweep, other",
        ],
    );
}

#[test]
fn filtered_neither_null_nor_object_is_an_error() {
    let text = replace_once(MANIFEST, "\"filtered\": null", "\"filtered\": \"yes\"");
    manifest_err(&text, None, &["`filtered`", "expected null or an object"]);
}

#[test]
fn empty_subjects_is_an_error() {
    let start = MANIFEST.find("\"subjects\": [").unwrap() + "\"subjects\": [".len();
    let end = MANIFEST.find("  ],\n  \"trials\"").unwrap();
    let text = format!("{}{}", &MANIFEST[..start], &MANIFEST[end..]);
    manifest_err(
        &text,
        None,
        &["`subjects`", "expected at least one subject"],
    );
}

#[test]
fn empty_trials_is_an_error() {
    let start = MANIFEST.find("\"trials\": [").unwrap() + "\"trials\": [".len();
    let end = MANIFEST.rfind("  ]\n}").unwrap();
    let text = format!("{}{}", &MANIFEST[..start], &MANIFEST[end..]);
    manifest_err(&text, None, &["`trials`", "expected at least one trial"]);
}

#[test]
fn non_positive_mass_is_an_error() {
    for mass in ["0", "-62.5"] {
        let text = replace_once(MANIFEST, "62.5", mass);
        manifest_err(
            &text,
            None,
            &["`subjects[1].mass_kg`", "expected a mass > 0 kg"],
        );
    }
}

#[test]
fn duplicate_subject_ids_are_an_error() {
    let text = replace_once(MANIFEST, "{ \"id\": \"S02\"", "{ \"id\": \"S01\"");
    manifest_err(
        &text,
        None,
        &[
            "`subjects[1].id`",
            "\"S01\" appears twice",
            "expected unique subject ids",
        ],
    );
}

#[test]
fn trial_of_unknown_subject_is_an_error() {
    let text = replace_once(MANIFEST, "\"subject\": \"S02\"", "\"subject\": \"S09\"");
    manifest_err(
        &text,
        None,
        &[
            "`trials[1].subject`",
            "\"S09\" is not the id of an entry of subjects",
        ],
    );
}

#[test]
fn duplicate_subject_trial_is_an_error() {
    let text = replace_once(
        MANIFEST,
        "{ \"subject\": \"S02\", \"trial\": 1, \"file\": \"S02_T01.csv\" }",
        "{ \"subject\": \"S01\", \"trial\": 1, \"file\": \"S02_T01.csv\" }",
    );
    manifest_err(
        &text,
        None,
        &[
            "`trials[1]`",
            "subject \"S01\" trial 1 appears twice",
            "expected unique",
        ],
    );
}

#[test]
fn file_escaping_the_directory_is_an_error() {
    for file in [
        "../S01_T01.csv",
        "sub/../../x.csv",
        "/etc/passwd",
        "..\\\\x.csv",
        "C:/x.csv",
        "",
    ] {
        let text = replace_once(
            MANIFEST,
            "\"file\": \"S02_T01.csv\"",
            &format!("\"file\": \"{file}\""),
        );
        manifest_err(
            &text,
            None,
            &[
                "`trials[1].file`",
                "expected a relative path inside the dataset directory",
            ],
        );
    }
}

#[test]
fn missing_trial_file_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    write_text_dataset(dir.path());
    std::fs::remove_file(dir.path().join("S02_T01.csv")).unwrap();
    let err = read_err(dir.path());
    assert_message(
        &err,
        &dir.path().join("S02_T01.csv"),
        None,
        &["cannot read"],
    );
}

// ---- trial file violations ----

#[test]
fn header_missing_column_is_an_error() {
    let text = CSV.replace(",head", "").replace(",0.0101", "");
    csv_err(
        &text,
        1,
        &["expected \"time_s,seat,trunk,head\"", "missing column head"],
    );
}

#[test]
fn header_extra_column_is_an_error() {
    let text = replace_once(
        CSV,
        "time_s,seat,trunk,head",
        "time_s,seat,trunk,head,floor",
    );
    csv_err(&text, 1, &["extra column floor"]);
}

#[test]
fn header_not_matching_channels_is_an_error() {
    let text = replace_once(CSV, "time_s,seat,trunk,head", "time_s,seat,head,trunk");
    csv_err(
        &text,
        1,
        &[
            "header is \"time_s,seat,head,trunk\"",
            "columns out of order",
        ],
    );
    let text = replace_once(CSV, "time_s,", "t,");
    csv_err(&text, 1, &["missing column time_s", "extra column t"]);
}

#[test]
fn empty_file_is_an_error() {
    csv_err(
        "",
        1,
        &["empty file, expected the header time_s,seat,trunk,head"],
    );
}

#[test]
fn byte_order_mark_is_an_error() {
    csv_err(
        &format!("\u{feff}{CSV}"),
        1,
        &[
            "byte-order mark",
            "expected the header time_s,seat,trunk,head",
        ],
    );
}

#[test]
fn header_without_rows_is_an_error() {
    csv_err(
        "time_s,seat,trunk,head\n",
        2,
        &["no samples", "expected at least one row"],
    );
}

#[test]
fn empty_cell_is_an_error() {
    let text = replace_once(CSV, "0.002,0.0140,", "0.002,,");
    csv_err(
        &text,
        4,
        &["empty cell in column `seat`", "expected a number"],
    );
}

#[test]
fn nan_or_inf_is_an_error() {
    for bad in ["NaN", "inf", "-infinity"] {
        let text = replace_once(CSV, "-0.0020", bad);
        csv_err(&text, 5, &["column `trunk`", "expected a finite number"]);
    }
}

#[test]
fn text_in_a_number_column_is_an_error() {
    let text = replace_once(CSV, "0.0099", "n/a");
    csv_err(&text, 3, &["\"n/a\" in column `head` is not a number"]);
    // The format has no quoting: a quoted number is text.
    let text = replace_once(CSV, "0.0099", "\"0.0099\"");
    csv_err(&text, 3, &["in column `head` is not a number"]);
    let text = replace_once(CSV, "0.003,", "3 ms,");
    csv_err(&text, 5, &["\"3 ms\" in column `time_s` is not a number"]);
}

#[test]
fn short_row_is_an_error() {
    let text = replace_once(CSV, ",-0.0031,0.0094", ",-0.0031");
    csv_err(&text, 4, &["3 cells, expected 4 (time_s,seat,trunk,head)"]);
}

#[test]
fn long_row_is_an_error() {
    let text = replace_once(CSV, ",-0.0031,0.0094", ",-0.0031,0.0094,1.0");
    csv_err(&text, 4, &["5 cells, expected 4"]);
}

#[test]
fn uneven_time_is_an_error() {
    // 1.2 ms instead of 1 ms: 20 % off a step; 1.005 ms (0.5 %) is accepted.
    let text = replace_once(CSV, "0.003,", "0.0032,");
    csv_err(
        &text,
        5,
        &["time step", "expected 0.001 s", "tolerance 1 %"],
    );
    let dir = with_csv(&replace_once(CSV, "0.001,", "0.001005,"));
    assert!(read(dir.path()).is_ok());
}

#[test]
fn backwards_time_is_an_error() {
    let text = replace_once(CSV, "0.003,", "0.001,");
    csv_err(
        &text,
        5,
        &[
            "goes backwards (line 4 has 0.002 s)",
            "expected increasing times",
        ],
    );
    let text = replace_once(CSV, "0.003,", "0.002,");
    csv_err(&text, 5, &["goes backwards"]);
}

#[test]
fn first_invalid_trial_in_manifest_order_is_reported() {
    // Both files are broken; trials are read in parallel, yet the error is
    // always the first trial's.
    let dir = tempfile::tempdir().unwrap();
    write_text_dataset(dir.path());
    std::fs::write(
        dir.path().join("S01_T01.csv"),
        replace_once(CSV, "0.0099", "x"),
    )
    .unwrap();
    std::fs::write(dir.path().join("S02_T01.csv"), "").unwrap();
    for _ in 0..20 {
        let err = read_err(dir.path());
        assert_message(&err, &dir.path().join("S01_T01.csv"), Some(3), &["\"x\""]);
    }
}

// ---- writing ----

/// Bit-exact equality, which `==` on f64 is not (`-0.0 == 0.0`).
fn assert_bits_eq(a: &biodyn::dataset::Dataset, b: &biodyn::dataset::Dataset) {
    assert_eq!(a.manifest, b.manifest);
    assert_eq!(a.trials.len(), b.trials.len());
    for (x, y) in a.trials.iter().zip(&b.trials) {
        assert_eq!((&x.subject, x.trial), (&y.subject, y.trial));
        assert_eq!(x.t0_s.to_bits(), y.t0_s.to_bits());
        for (cx, cy) in x.channels.iter().zip(&y.channels) {
            let bx: Vec<u64> = cx.iter().map(|v| v.to_bits()).collect();
            let by: Vec<u64> = cy.iter().map(|v| v.to_bits()).collect();
            assert_eq!(bx, by);
        }
    }
}

#[test]
fn round_trip_without_decimals_is_bit_exact() {
    let mut ds = synthetic(&["seat", "pelvis", "head"], 1000.0, 2, 2, 500, 7);
    // Values the shortest-text path must get right.
    let awkward = [
        -0.0,
        5e-324,
        1e-300,
        2.2250738585072014e-308,
        1e16,
        -1.7976931348623157e308,
        0.1,
        1.0 / 3.0,
    ];
    ds.trials[0].channels[1][..awkward.len()].copy_from_slice(&awkward);
    ds.trials[1].t0_s = 1.0 / 3.0;
    ds.manifest
        .extra
        .insert("lab".into(), serde_json::json!({"site": "Z", "n": [1, 2]}));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out");
    write(&path, &ds, &WriteOptions::default()).unwrap();
    assert_bits_eq(&read(&path).unwrap(), &ds);
}

#[test]
fn round_trip_with_decimals_rounds_values_and_keeps_spacing() {
    for fs in [1000.0, 1024.0, 300.0] {
        let ds = synthetic(&["seat", "head"], fs, 1, 3, 800, 11);
        let dir = tempfile::tempdir().unwrap();
        let opts = WriteOptions {
            decimals: Some(4),
            overwrite: false,
        };
        write(dir.path(), &ds, &opts).unwrap();
        let back = read(dir.path()).unwrap();
        assert_eq!(back.manifest, ds.manifest);
        for (x, y) in back.trials.iter().zip(&ds.trials) {
            assert!(
                (x.t0_s - y.t0_s).abs() <= 0.5 / fs,
                "{} vs {}",
                x.t0_s,
                y.t0_s
            );
            for (cx, cy) in x.channels.iter().zip(&y.channels) {
                assert_eq!(cx.len(), cy.len());
                for (a, b) in cx.iter().zip(cy) {
                    assert!((a - b).abs() <= 0.5e-4 + 1e-12, "{a} vs {b}");
                }
            }
        }
    }
}

#[test]
fn written_text_is_exactly_the_format() {
    let mut ds = synthetic(&["seat", "head"], 1000.0, 1, 1, 3, 1);
    ds.trials[0].t0_s = 0.25;
    ds.trials[0].channels = vec![vec![0.01234, -1.0, 2.5], vec![0.0, 1e-7, -2.71875]];
    let dir = tempfile::tempdir().unwrap();
    let fixed = dir.path().join("fixed");
    write(
        &fixed,
        &ds,
        &WriteOptions {
            decimals: Some(2),
            overwrite: false,
        },
    )
    .unwrap();
    assert_eq!(
        std::fs::read_to_string(fixed.join("S01_T01.csv")).unwrap(),
        "time_s,seat,head\n0.250,0.01,0.00\n0.251,-1.00,0.00\n0.252,2.50,-2.72\n"
    );
    let shortest = dir.path().join("shortest");
    write(&shortest, &ds, &WriteOptions::default()).unwrap();
    assert_eq!(
        std::fs::read_to_string(shortest.join("S01_T01.csv")).unwrap(),
        "time_s,seat,head\n0.25,0.01234,0\n0.251,-1,1e-7\n0.252,2.5,-2.71875\n"
    );
    let manifest = std::fs::read_to_string(shortest.join("manifest.json")).unwrap();
    let keys: Vec<&str> = manifest
        .lines()
        .filter(|l| l.starts_with("  \"") && !l.starts_with("    "))
        .map(|l| l.trim().split('"').nth(1).unwrap())
        .collect();
    assert_eq!(
        keys,
        [
            "format",
            "name",
            "description",
            "sample_rate_hz",
            "units",
            "input",
            "channels",
            "excitation",
            "filtered",
            "subjects",
            "trials"
        ]
    );
    assert!(manifest.contains("\n  \"filtered\": null,\n"));
    assert!(manifest.ends_with("}\n"));
}

#[test]
fn write_is_byte_deterministic() {
    let ds = synthetic(&["seat", "trunk", "head"], 500.0, 3, 2, 300, 3);
    let dir = tempfile::tempdir().unwrap();
    for opts in [
        WriteOptions::default(),
        WriteOptions {
            decimals: Some(3),
            overwrite: false,
        },
    ] {
        let (a, b) = (
            dir.path().join(format!("a{:?}", opts.decimals)),
            dir.path().join(format!("b{:?}", opts.decimals)),
        );
        write(&a, &ds, &opts).unwrap();
        write(&b, &ds, &opts).unwrap();
        for f in std::iter::once("manifest.json".to_string())
            .chain(ds.manifest.trials.iter().map(|t| t.file.clone()))
        {
            assert_eq!(
                std::fs::read(a.join(&f)).unwrap(),
                std::fs::read(b.join(&f)).unwrap(),
                "{f}"
            );
        }
    }
}

#[test]
fn write_refuses_to_overwrite_unless_asked() {
    let ds = synthetic(&["seat", "head"], 1000.0, 1, 2, 50, 5);
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), &ds, &WriteOptions::default()).unwrap();
    let err = write(dir.path(), &ds, &WriteOptions::default()).unwrap_err();
    assert!(matches!(err, DatasetError::Exists { .. }));
    assert_message(
        &err,
        &dir.path().join("manifest.json"),
        None,
        &["already exists", "overwrite"],
    );

    // A stray trial file alone also stops it, before anything is written.
    let fresh = tempfile::tempdir().unwrap();
    std::fs::write(fresh.path().join("S01_T02.csv"), "keep me").unwrap();
    let err = write(fresh.path(), &ds, &WriteOptions::default()).unwrap_err();
    assert_message(
        &err,
        &fresh.path().join("S01_T02.csv"),
        None,
        &["already exists"],
    );
    assert!(!fresh.path().join("manifest.json").exists());
    assert!(!fresh.path().join("S01_T01.csv").exists());

    let mut changed = ds.clone();
    changed.trials[0].channels[0][0] = 42.0;
    write(
        dir.path(),
        &changed,
        &WriteOptions {
            decimals: None,
            overwrite: true,
        },
    )
    .unwrap();
    assert_eq!(read(dir.path()).unwrap().trials[0].channels[0][0], 42.0);
}

#[test]
fn write_rejects_data_that_does_not_fit_the_manifest() {
    let ds = synthetic(&["seat", "head"], 1000.0, 1, 2, 50, 5);
    let dir = tempfile::tempdir().unwrap();
    let mut bad = ds.clone();
    bad.trials[1].channels.pop();
    let err = write(dir.path(), &bad, &WriteOptions::default()).unwrap_err();
    assert_message(
        &err,
        &dir.path().join("S01_T02.csv"),
        None,
        &["subject S01 trial 2", "1 channels, expected 2"],
    );
    let mut bad = ds.clone();
    bad.trials[0].channels[1].truncate(10);
    let err = write(dir.path(), &bad, &WriteOptions::default()).unwrap_err();
    assert!(
        err.to_string()
            .contains("channel `head` has 10 samples, expected 50"),
        "{err}"
    );
    let mut bad = ds.clone();
    bad.trials[0].channels[0][3] = f64::NAN;
    let err = write(dir.path(), &bad, &WriteOptions::default()).unwrap_err();
    assert!(
        err.to_string()
            .contains("sample 3 is NaN, expected a finite number"),
        "{err}"
    );
    let mut bad = ds;
    bad.manifest.sample_rate_hz = -1.0;
    let err = write(dir.path(), &bad, &WriteOptions::default()).unwrap_err();
    assert!(err.to_string().contains("`sample_rate_hz`"), "{err}");
    assert!(
        std::fs::read_dir(dir.path()).unwrap().next().is_none(),
        "nothing written"
    );
}

// ---- properties: never a panic ----

/// Every JSON pointer into `v` (the root is "").
fn pointers(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                pointers(
                    x,
                    format!("{at}/{}", k.replace('~', "~0").replace('/', "~1")),
                    out,
                );
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                pointers(x, format!("{at}/{i}"), out);
            }
        }
        _ => {}
    }
    out.push(at);
}

#[derive(Clone, Debug)]
enum Mutation {
    Drop(usize),
    Rename(usize, String),
    Replace(usize, Value),
}

fn json_value() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(Value::from),
        any::<f64>().prop_map(Value::from),
        "[a-zA-Z0-9 ./_^-]{0,12}".prop_map(Value::from),
        Just(serde_json::json!([])),
        Just(serde_json::json!({})),
        Just(serde_json::json!(["seat", 1, null])),
        Just(serde_json::json!({"kind": "sine"})),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Drop),
        (any::<usize>(), "[a-z_]{1,10}").prop_map(|(i, k)| Mutation::Rename(i, k)),
        (any::<usize>(), json_value()).prop_map(|(i, v)| Mutation::Replace(i, v)),
    ]
}

/// Applies `m` at one of the pointers of `v`, chosen by its index.
fn apply(v: &mut Value, m: &Mutation) {
    let mut all = Vec::new();
    pointers(v, String::new(), &mut all);
    let pick = |i: usize| all[i % all.len()].clone();
    match m {
        Mutation::Replace(i, new) => {
            if let Some(x) = v.pointer_mut(&pick(*i)) {
                *x = new.clone();
            }
        }
        Mutation::Drop(i) | Mutation::Rename(i, _) => {
            let p = pick(*i);
            let Some((parent, key)) = p.rsplit_once('/') else {
                return;
            };
            let key = key.replace("~1", "/").replace("~0", "~");
            match v.pointer_mut(parent) {
                Some(Value::Object(o)) => {
                    if let Some(x) = o.remove(&key) {
                        if let Mutation::Rename(_, k) = m {
                            o.insert(k.clone(), x);
                        }
                    }
                }
                Some(Value::Array(a)) => {
                    if let Ok(i) = key.parse::<usize>() {
                        if i < a.len() {
                            a.remove(i);
                        }
                    }
                }
                _ => {}
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn arbitrary_bytes_as_trial_file_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let dir = with_csv("");
        std::fs::write(dir.path().join("S01_T01.csv"), &bytes).unwrap();
        let _ = read(dir.path());
    }

    #[test]
    fn csv_like_text_as_trial_file_never_panics(body in "[0-9.,eE+nNaIf \n\r-]{0,400}") {
        let dir = with_csv(&format!("time_s,seat,trunk,head\n{body}"));
        let _ = read(dir.path());
    }

    #[test]
    fn arbitrary_bytes_as_manifest_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let dir = with_manifest("");
        std::fs::write(dir.path().join("manifest.json"), &bytes).unwrap();
        prop_assert!(read(dir.path()).is_err());
    }

    #[test]
    fn mutated_manifest_never_panics(mutations in prop::collection::vec(mutation(), 1..4)) {
        let mut v: Value = serde_json::from_str(MANIFEST).unwrap();
        for m in &mutations {
            apply(&mut v, m);
        }
        let dir = with_manifest(&serde_json::to_string_pretty(&v).unwrap());
        if let Ok(ds) = read(dir.path()) {
            // Whatever is accepted is consistent.
            prop_assert_eq!(ds.trials.len(), ds.manifest.trials.len());
            prop_assert!(ds.trials.iter().all(|t| t.channels.len() == ds.manifest.channels.len()));
        }
    }
}
