//! Praat TextGrids (src/corpus/textgrid.rs) against an independent reader,
//! praatio (tests/reference/textgrid_ref.py), and bad ones through the CLI.

use crate::common;

use std::path::{Path, PathBuf};

use serde_json::Value;
use talkface::corpus::textgrid::{self, Interval, Point, Tier, TierItems, TextGrid};

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/textgrid_ref.py")
}

/// praatio's reading of `files` ({path: grid}).
fn praatio_read(files: &[PathBuf]) -> Value {
    let out = std::process::Command::new("python3").arg(script()).arg("read").args(files).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// praatio's long and short rewrites of `file`, and the long one in UTF-16 (LE and BE).
fn praatio_variants(file: &Path, out: &Path) -> Vec<PathBuf> {
    std::fs::create_dir_all(out).unwrap();
    let status = std::process::Command::new("python3").arg(script()).arg("variants").arg(file).arg(out).status().unwrap();
    assert!(status.success());
    ["long", "short", "long_utf16le", "long_utf16be"].iter().map(|n| out.join(format!("{n}.TextGrid"))).collect()
}

fn close(a: f64, b: &Value) -> bool {
    (a - b.as_f64().unwrap()).abs() <= 1e-9
}

/// talkface's grid against praatio's JSON of the same file.
fn agree(file: &Path, g: &TextGrid, r: &Value) {
    let what = file.display();
    assert!(r.get("error").is_none(), "{what}: praatio refused it: {}", r["error"]);
    assert!(close(g.start_s, &r["xmin"]) && close(g.end_s, &r["xmax"]), "{what}: span");
    let tiers = r["tiers"].as_array().unwrap();
    assert_eq!(g.tiers.len(), tiers.len(), "{what}: tiers");
    for (t, rt) in g.tiers.iter().zip(tiers) {
        assert_eq!(t.name, rt["name"].as_str().unwrap(), "{what}");
        assert_eq!(t.kind(), rt["kind"].as_str().unwrap(), "{what}: {}", t.name);
        assert!(close(t.start_s, &rt["xmin"]) && close(t.end_s, &rt["xmax"]), "{what}: {} span", t.name);
        let entries = rt["entries"].as_array().unwrap();
        assert_eq!(t.len(), entries.len(), "{what}: {} items", t.name);
        match &t.items {
            TierItems::Intervals(v) => {
                for (iv, e) in v.iter().zip(entries) {
                    let ok = close(iv.start_s, &e[0]) && close(iv.end_s, &e[1]) && iv.label == e[2].as_str().unwrap();
                    assert!(ok, "{what}: {} {iv:?} vs {e}", t.name);
                }
            }
            TierItems::Points(v) => {
                for (p, e) in v.iter().zip(entries) {
                    assert!(close(p.time_s, &e[0]) && p.label == e[1].as_str().unwrap(), "{what}: {} {p:?} vs {e}", t.name);
                }
            }
        }
    }
}

/// A grid with what trips readers up: non-ASCII IPA and SAMPA labels, a
/// quote, an empty label, a point tier, a tier that starts late.
fn tricky() -> TextGrid {
    let iv = |a: f64, b: f64, l: &str| Interval { start_s: a, end_s: b, label: l.into() };
    TextGrid {
        start_s: 0.0,
        end_s: 1.5,
        tiers: vec![
            Tier {
                name: "phones".into(),
                start_s: 0.0,
                end_s: 1.5,
                items: TierItems::Intervals(vec![iv(0.0, 0.2, ""), iv(0.2, 0.45, "ʃ"), iv(0.45, 0.9, "a:"), iv(0.9, 1.5, "say \"hi\"")]),
            },
            Tier { name: "wörter".into(), start_s: 0.2, end_s: 1.5, items: TierItems::Intervals(vec![iv(0.2, 1.5, "Schah")]) },
            Tier {
                name: "events".into(),
                start_s: 0.0,
                end_s: 1.5,
                items: TierItems::Points(vec![Point { time_s: 0.3, label: "click".into() }, Point { time_s: 1.25, label: String::new() }]),
            },
        ],
    }
}

#[test]
fn reads_as_praatio_does_on_every_shared_textgrid_and_its_variants() {
    let Some(shared) = common::shared_dir("textgrid") else { return };
    if !common::python_modules("textgrid", &["praatio"]) {
        return;
    }
    let labels = shared.join("data/vtl-synth/labels");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&labels).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert_eq!(files.len(), 50, "{}", labels.display());
    let dir = tempfile::tempdir().unwrap();
    // praatio rewrites two shared grids and talkface's own tricky one in the
    // long, short and UTF-16 forms; every file is read by both readers.
    let own = dir.path().join("tricky.TextGrid");
    tricky().write(&own).unwrap();
    let mut all = files.clone();
    for (k, f) in [&files[0], &files[49], &own].into_iter().enumerate() {
        all.extend(praatio_variants(f, &dir.path().join(format!("v{k}"))));
    }
    all.push(own.clone());
    all.extend(synth_labels(&dir.path().join("synth")));
    let reference = praatio_read(&all);
    for f in &all {
        let g = textgrid::read(f).unwrap_or_else(|e| panic!("{e}"));
        agree(f, &g, &reference[f.to_str().unwrap()]);
    }
    assert_eq!(textgrid::read(&own).unwrap(), tricky(), "the writer's file reads back to the grid");
    // Both UTF-16 byte orders were among them.
    assert!(std::fs::read(dir.path().join("v2/long_utf16be.TextGrid")).unwrap().starts_with(&[0xFE, 0xFF]));
    println!("textgrid: {} files agree with praatio", all.len());
}

/// `talkface synth`'s labels (2 sentences): each grid read through the
/// corpus, its words those of the sentence's text and its phones tier
/// covering the audio without gaps; returns their paths.
fn synth_labels(dir: &Path) -> Vec<PathBuf> {
    use talkface::synth::{self, SynthParams};
    let params = SynthParams { speakers: 1, sentences: 2, takes: 1, ..SynthParams::default() };
    synth::write_corpus(&synth::generate(&params).unwrap(), dir, false).unwrap();
    let corpus = talkface::corpus::Corpus::open(dir).unwrap();
    let mut out = Vec::new();
    for u in &corpus.utterances {
        let g = corpus.load_labels(u).unwrap().expect("synth writes labels/<id>.TextGrid");
        let duration_s = corpus.load_audio(u, 0).unwrap().duration_secs();
        assert!((g.end_s - duration_s).abs() < 1e-9, "{}: grid to {} s, audio {duration_s} s", u.id, g.end_s);
        let words: Vec<&str> = g.tier("words").unwrap().intervals().iter().map(|i| i.label.as_str()).filter(|l| !l.is_empty()).collect();
        let text: Vec<&str> = u.text.split(|c: char| !c.is_alphanumeric()).filter(|w| !w.is_empty()).collect();
        assert_eq!(words, text, "{}", u.id);
        let phones = g.tier("phones").unwrap().intervals();
        assert!(phones.len() > words.len() + 2, "{}", u.id);
        assert!(phones.windows(2).all(|w| w[0].end_s == w[1].start_s), "{}: gaps", u.id);
        assert_eq!((phones[0].start_s, phones[0].label.as_str(), phones.last().unwrap().label.as_str()), (0.0, "", ""), "{}", u.id);
        out.push(u.labels_path.clone().unwrap());
    }
    out
}

/// A one-speaker synthetic corpus with `labels/<first id>.TextGrid` = `bytes`.
fn corpus_with_labels(dir: &Path, bytes: &[u8]) -> (PathBuf, PathBuf) {
    use talkface::synth::{self, SynthParams};
    let params = SynthParams { speakers: 1, sentences: 1, takes: 2, ..SynthParams::default() };
    let c = dir.join("corpus");
    synth::write_corpus(&synth::generate(&params).unwrap(), &c, false).unwrap();
    let corpus = talkface::corpus::Corpus::open(&c).unwrap();
    let id = &corpus.utterances[0].id;
    std::fs::create_dir_all(c.join("labels")).unwrap();
    let path = c.join("labels").join(format!("{id}.TextGrid"));
    std::fs::write(&path, bytes).unwrap();
    (c, path)
}

#[test]
fn bad_textgrids_are_one_line_naming_the_file_with_exit_2() {
    let good = tricky().to_long_text();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("overlap", good.replacen("xmin = 0.45", "xmin = 0.4", 1).into_bytes(), "overlaps the interval before it"),
        ("beyond the audio", good.replace("1.5", "99").into_bytes(), "beyond the audio"),
        ("Latin-1", good.replace("wörter", "w\u{1}rter").bytes().map(|b| if b == 1 { 0xF6 } else { b }).collect(), "not UTF-8"),
        ("truncated", good.as_bytes()[..good.len() / 2].to_vec(), "the file ends where"),
    ];
    for (name, bytes, want) in cases {
        let dir = tempfile::tempdir().unwrap();
        let (c, path) = corpus_with_labels(dir.path(), &bytes);
        let (code, _, err) = common::run_talkface(&["corpus".as_ref(), c.as_os_str(), "--full".as_ref()]);
        assert_eq!(code, 2, "{name}: {err}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{name}: {err}");
        assert!(lines[0].contains(path.to_str().unwrap()) && lines[0].contains(want), "{name}: {err}");
    }
    // The good one is listed with its tiers.
    let dir = tempfile::tempdir().unwrap();
    let (c, _) = corpus_with_labels(dir.path(), good.as_bytes());
    let (code, out, err) = common::run_talkface(&["corpus".as_ref(), c.as_os_str(), "--full".as_ref()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("labels: tier phones: 4 intervals, tier wörter: 1 intervals, tier events: 2 points"), "{out}");
    assert!(out.contains("labels: 2 of 2 utterances have a TextGrid"), "{out}");
}

/// `eval --by-label phones` on a synthetic corpus (its labels from
/// `talkface synth`): the class table and its JSON, frames that add up to
/// the held-out frames, and one line with exit 2 for a tier that is not
/// there or a corpus without labels.
#[test]
fn eval_by_label_scores_each_phone_class() {
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let json = dir.path().join("e.json");
    let args = |extra: &[&str]| {
        let mut a: Vec<std::ffi::OsString> = vec!["eval".into(), "--corpus".into(), c.clone().into(), "--model".into(), m.clone().into()];
        a.extend(extra.iter().map(|s| s.into()));
        a
    };
    let run = |a: Vec<std::ffi::OsString>| common::run_talkface(&a.iter().map(|s| s.as_os_str()).collect::<Vec<_>>());
    let (code, out, err) = run(args(&["--by-label", "phones", "--json", json.to_str().unwrap()]));
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("by label: tier phones (arpabet), speaker spk1"), "{out}");
    let v: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let r = &v["by_label"][0];
    assert_eq!(r["tier"], "phones");
    let ests = r["estimators"].as_array().unwrap();
    assert_eq!(ests.iter().map(|e| e[0].as_str().unwrap()).collect::<Vec<_>>(), ["neural", "linear"]);
    // Every held-out frame lies in one interval of the phones tier (it
    // covers the audio), so the classes' frames add up to the held-out frames.
    let held_out = r["frames"].as_u64().unwrap();
    assert_eq!(r["utterances"], 2, "two held-out takes (t3 of two sentences)");
    let classes = ests[0][1].as_array().unwrap();
    assert_eq!(classes.iter().map(|c| c["frames"].as_u64().unwrap()).sum::<u64>(), held_out);
    for name in ["silence", "bilabial"] {
        assert!(classes.iter().any(|c| c["class"] == name), "{name}: {classes:?}");
    }
    for c in classes {
        assert!(c["rmse"].as_f64().unwrap() >= 0.0);
        assert!(c["r"].as_f64().is_none_or(|r| (-1.0..=1.0).contains(&r)), "{c}");
    }
    let (code, _, err) = run(args(&["--by-label", "syllables"]));
    assert_eq!(code, 2, "{err}");
    assert!(err.trim().lines().count() == 1 && err.contains(".TextGrid: no tier `syllables` (tiers: words, phones)"), "{err}");
    for entry in std::fs::read_dir(c.join("labels")).unwrap() {
        std::fs::remove_file(entry.unwrap().path()).unwrap();
    }
    let (code, _, err) = run(args(&["--by-label", "phones"]));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no held-out take of speaker spk1 has a TextGrid"), "{err}");
}

/// `study --by-label phones`: every row of the JSON carries its class
/// scores, and the table shows them for the paper's neural row and the best.
#[test]
fn study_by_label_scores_every_row() {
    let dir = tempfile::tempdir().unwrap();
    let (c, _) = common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let json = dir.path().join("s.json");
    let args = ["study", "--corpus", c.to_str().unwrap(), "--feature-sets", "lsp", "--grid-estimators", "linear,ridge", "--contexts", "3", "--by-label", "phones", "--json", json.to_str().unwrap()];
    let (code, out, err) = common::run_talkface(&args.iter().map(std::ffi::OsStr::new).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("by label, speaker spk1:") && out.contains("lsp ridge ±3 RMSE (mm)"), "{out}");
    let v: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 2);
    for r in results {
        let classes = r["by_label"].as_array().unwrap();
        assert!(classes.iter().any(|c| c["class"] == "bilabial"), "{r}");
    }
    // The two rows pool the same frames.
    let frames = |r: &Value| r["by_label"].as_array().unwrap().iter().map(|c| c["frames"].as_u64().unwrap()).sum::<u64>();
    assert_eq!(frames(&results[0]), frames(&results[1]));
}
