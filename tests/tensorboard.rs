//! TensorBoard event files read back with a reader of this file's own (the TFRecord framing
//! with its masked CRC-32C, and the protobuf of `Event` decoded field by field, both from the
//! formats' documentation): what a run logs is what its `scores.csv` and `evals.csv` say.

use crate::common::{a2c, text};
use std::collections::BTreeMap;
use std::path::Path;

/// One decoded scalar event: (tag, step, value).
type Scalar = (String, u64, f32);

fn varint(bytes: &[u8], at: &mut usize) -> u64 {
    let (mut value, mut shift) = (0u64, 0);
    loop {
        let b = bytes[*at];
        *at += 1;
        value |= u64::from(b & 0x7f) << shift;
        if b < 0x80 {
            return value;
        }
        shift += 7;
    }
}

/// The fields of a protobuf message: (field number, wire type, payload bytes).
fn fields(message: &[u8]) -> Vec<(u64, u64, Vec<u8>)> {
    let mut at = 0;
    let mut out = Vec::new();
    while at < message.len() {
        let key = varint(message, &mut at);
        let (field, wire) = (key >> 3, key & 7);
        let payload = match wire {
            0 => varint(message, &mut at).to_le_bytes().to_vec(),
            1 => {
                at += 8;
                message[at - 8..at].to_vec()
            }
            2 => {
                let n = varint(message, &mut at) as usize;
                at += n;
                message[at - n..at].to_vec()
            }
            5 => {
                at += 4;
                message[at - 4..at].to_vec()
            }
            other => panic!("wire type {other}"),
        };
        out.push((field, wire, payload));
    }
    out
}

#[allow(clippy::manual_rotate)] // the mask as the format's documentation writes it
fn masked(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    ((crc >> 15) | (crc << 17)).wrapping_add(0xa282_ead8)
}

/// Every record of an event file, checked, and the scalars of its summary events.
fn read_events(path: &Path) -> (Option<String>, Vec<Scalar>) {
    let bytes = std::fs::read(path).unwrap();
    let (mut at, mut version, mut scalars) = (0, None, Vec::new());
    while at < bytes.len() {
        let length = &bytes[at..at + 8];
        let n = u64::from_le_bytes(length.try_into().unwrap()) as usize;
        let crc = u32::from_le_bytes(bytes[at + 8..at + 12].try_into().unwrap());
        assert_eq!(crc, masked(length), "length CRC at byte {at}");
        let data = &bytes[at + 12..at + 12 + n];
        let crc = u32::from_le_bytes(bytes[at + 12 + n..at + 16 + n].try_into().unwrap());
        assert_eq!(crc, masked(data), "data CRC at byte {at}");
        at += 16 + n;
        let mut step = 0;
        for (field, wire, payload) in fields(data) {
            match (field, wire) {
                (2, 0) => step = u64::from_le_bytes(payload.try_into().unwrap()),
                (3, 2) => version = Some(String::from_utf8(payload).unwrap()),
                (5, 2) => {
                    for (_, _, value) in fields(&payload) {
                        let mut tag = String::new();
                        let mut simple = f32::NAN;
                        for (f, _, p) in fields(&value) {
                            match f {
                                1 => tag = String::from_utf8(p).unwrap(),
                                2 => simple = f32::from_le_bytes(p.try_into().unwrap()),
                                _ => {}
                            }
                        }
                        scalars.push((tag, step, simple));
                    }
                }
                _ => {}
            }
        }
    }
    (version, scalars)
}

/// Trains the a2c preset on Pendulum into `dir` with `extra` arguments.
fn train_a2c(dir: &Path, extra: &[&str]) {
    let mut args = vec![
        "train",
        "pendulum",
        "--preset",
        "a2c",
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = a2c(&args);
    assert!(out.status.success(), "{}", text(&out.stderr));
}

/// The rows of a CSV file of numbers, without its header.
fn numbers(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect()
}

#[test]
fn a_runs_event_file_says_what_its_csv_files_say() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let evaluations = ["--set", "eval_every_steps=4000", "--set", "eval_episodes=5"];
    train_a2c(
        &dir,
        &[["--max-steps", "12000"].as_slice(), &evaluations].concat(),
    );
    let files: Vec<_> = std::fs::read_dir(dir.join("tb")).unwrap().collect();
    assert_eq!(files.len(), 1);
    let (version, scalars) = read_events(&files[0].as_ref().unwrap().path());
    assert_eq!(version.as_deref(), Some("brain.Event:2"));
    let mut by_tag: BTreeMap<&str, Vec<(u64, f32)>> = BTreeMap::new();
    for (tag, step, value) in &scalars {
        by_tag.entry(tag).or_default().push((*step, *value));
    }
    // Every episode of scores.csv: its steps, score and rolling mean.
    let rows = numbers(&dir.join("scores.csv"));
    let logged = &by_tag["episode/score"];
    assert_eq!(logged.len(), rows.len());
    for ((step, score), row) in logged.iter().zip(&rows) {
        assert_eq!(*step, row[1] as u64);
        assert_eq!(*score, row[2] as f32);
    }
    let rolling: Vec<f32> = by_tag["episode/rolling_mean"].iter().map(|p| p.1).collect();
    assert_eq!(
        rolling,
        rows.iter().map(|r| r[3] as f32).collect::<Vec<_>>()
    );
    // Every evaluation of evals.csv.
    let evals = numbers(&dir.join("evals.csv"));
    let logged: Vec<(u64, f32)> = by_tag["eval/mean_return"].clone();
    let expected: Vec<(u64, f32)> = evals.iter().map(|e| (e[0] as u64, e[2] as f32)).collect();
    assert_eq!(logged, expected);
    // The updates, at least 1000 steps apart, with the a2c preset's clipping and schedule.
    let losses = &by_tag["loss/actor"];
    assert!(losses.len() >= 5, "{losses:?}");
    assert!(losses.windows(2).all(|w| w[1].0 >= w[0].0 + 1000));
    for tag in [
        "loss/critic",
        "policy/entropy",
        "train/grad_norm",
        "train/learning_rate",
    ] {
        assert_eq!(by_tag[tag].len(), losses.len(), "{tag}");
    }
    let rates = &by_tag["train/learning_rate"];
    assert!(
        rates.windows(2).all(|w| w[1].1 < w[0].1),
        "a linear decay: {rates:?}"
    );
    assert!(by_tag["train/steps_per_second"].iter().all(|p| p.1 > 0.0));
}

#[test]
fn tensorboard_is_off_with_its_key() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    train_a2c(&dir, &["--max-steps", "1000", "--set", "tensorboard=false"]);
    assert!(!dir.join("tb").exists());
}
