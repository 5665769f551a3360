//! The record files of ferrogym::experiment::records: every one kept under results/ and models/
//! (written by older versions, format 0) still reads with today's structs, and a written record
//! reads back equal, NaN means included.

use std::path::{Path, PathBuf};

use ferrogym::experiment::records::{
    self, BehaviourReport, CurvePoint, EvalReport, GroupRecord, ScheduleReport, ScheduleSessions, StudyReport,
};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|e| e == "json") {
            out.push(p);
        }
    }
}

#[test]
fn every_kept_record_file_reads_with_todays_structs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut all = Vec::new();
    files(&root.join("results"), &mut all);
    files(&root.join("models"), &mut all);
    let mut read = std::collections::BTreeMap::<&str, usize>::new();
    for p in &all {
        let name = p.file_name().unwrap().to_str().unwrap();
        let r = match name {
            "eval.json" => records::read::<EvalReport>(p).map(|_| ()),
            "schedule.json" => records::read::<ScheduleReport>(p).map(|_| ()),
            "study.json" => records::read::<StudyReport>(p).map(|_| ()),
            "behaviour.json" => records::read::<BehaviourReport>(p).map(|_| ()),
            "curves.json" => records::read::<Vec<GroupRecord>>(p).map(|_| ()),
            "sessions.json" => {
                let v: serde_json::Value = records::read(p).unwrap();
                if v.is_array() {
                    records::read::<Vec<GroupRecord>>(p).map(|_| ())
                } else {
                    records::read::<ScheduleSessions>(p).map(|_| ())
                }
            }
            _ => continue,
        };
        r.unwrap_or_else(|e| panic!("{e:#}"));
        *read.entry(name).or_default() += 1;
    }
    // The kinds results/ keeps today; a rename that hid them would read nothing and pass.
    for kind in ["eval.json", "schedule.json", "study.json", "behaviour.json", "curves.json", "sessions.json"] {
        assert!(read.get(kind).copied().unwrap_or(0) >= 1, "no {kind} read: {read:?}");
    }
}

#[test]
fn a_written_record_reads_back_with_its_version_and_nans() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sessions.json");
    let doc = ScheduleSessions {
        format_version: records::FORMAT_VERSION,
        env: "capsule-track".into(),
        description: "d".into(),
        sessions: vec![],
        curve: vec![CurvePoint { hours: 0.5, mean: f64::NAN, std: 1.0 }],
    };
    records::write(&path, &doc).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("\"format_version\": 1") && text.contains("\"mean\": null"), "{text}");
    let back: ScheduleSessions = records::read(&path).unwrap();
    assert_eq!(back.format_version, records::FORMAT_VERSION);
    assert!(back.curve[0].mean.is_nan() && back.curve[0].std == 1.0);
    // A file of another shape is an error naming the file.
    std::fs::write(&path, "{\"env\": 3}").unwrap();
    let e = records::read::<ScheduleSessions>(&path).unwrap_err();
    assert!(format!("{e:#}").contains("sessions.json"), "{e:#}");
}
