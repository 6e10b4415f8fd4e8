//! Full disks and read-only folders, on real small file systems (tmpfs mounts; needs root, as CI
//! has, and skips elsewhere):
//!
//! - a run on a file system too small for it fails with a one-line error that says so, leaves no
//!   temporary or half-written file (every file the manifest or an item ledger records has its
//!   recorded bytes), and completes after space is freed, with the same outputs as a run that
//!   never ran out;
//! - a read-only run folder fails at once, before any stage runs, with a clear error.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use serde_json::Value;

use crate::common;

/// The short demo (every stage, a few MB).
fn run(out: &Path) -> Output {
    common::short_demo_command(out).output().unwrap()
}

/// A tmpfs of `mb` MiB mounted on a fresh folder, unmounted when dropped.
struct Tmpfs {
    dir: tempfile::TempDir,
}

impl Tmpfs {
    fn mount(mb: u64) -> Option<Self> {
        let dir = tempfile::tempdir().unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={mb}m"), "tmpfs"])
            .arg(dir.path())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        ok.then_some(Self { dir })
    }
    fn path(&self) -> &Path {
        self.dir.path()
    }
    fn remount(&self, opt: &str) {
        let s = Command::new("mount").args(["-o", &format!("remount,{opt}")]).arg(self.path()).status().unwrap();
        assert!(s.success(), "remount {opt}");
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

fn mount_or_skip(mb: u64) -> Option<Tmpfs> {
    let t = Tmpfs::mount(mb);
    if t.is_none() {
        common::skip("cannot mount a tmpfs (needs root)");
    }
    t
}

fn du(dir: &Path) -> u64 {
    walkdir::WalkDir::new(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.metadata().ok())
        .filter(|m| m.is_file())
        .map(|m| m.len())
        .sum()
}

fn files(dir: &Path) -> Vec<PathBuf> {
    walkdir::WalkDir::new(dir)
        .into_iter()
        .flatten()
        .filter(|e| e.file_type().is_file())
        .map(|e| e.into_path())
        .collect()
}

fn manifest(out: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap()
}

/// Every file the manifest's stages or the item ledgers record has its recorded size and hash.
fn recorded_files_intact(out: &Path) {
    let check = |f: &Value, what: &str| {
        let p = out.join(f["path"].as_str().unwrap());
        let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{what}: {}: {e}", p.display()));
        assert_eq!(bytes.len() as u64, f["size"].as_u64().unwrap(), "{what}: {}", p.display());
        assert_eq!(blake3::hash(&bytes).to_hex().to_string(), f["blake3"].as_str().unwrap(), "{what}: {}", p.display());
    };
    if out.join("manifest.json").exists() {
        for s in manifest(out)["stages"].as_array().unwrap() {
            for f in s["outputs"].as_array().unwrap() {
                check(f, "manifest");
            }
        }
    }
    for e in files(&out.join(".neuromorph/items")) {
        if e.to_string_lossy().ends_with(".failed.json") {
            continue;
        }
        let rec: Value = serde_json::from_slice(&std::fs::read(&e).unwrap())
            .unwrap_or_else(|err| panic!("ledger record {} unreadable: {err}", e.display()));
        for f in rec["outputs"].as_array().unwrap() {
            check(f, &e.display().to_string());
        }
    }
}

/// (stage, path, blake3) of every recorded output.
fn outputs(out: &Path) -> Vec<(String, String, String)> {
    let mut v = Vec::new();
    for s in manifest(out)["stages"].as_array().unwrap() {
        for f in s["outputs"].as_array().unwrap() {
            v.push((s["name"].to_string(), f["path"].to_string(), f["blake3"].to_string()));
        }
    }
    v
}

#[test]
fn out_of_space_fails_cleanly_and_completes_after_space_is_freed() {
    // How much the run needs, from a run on the ordinary disk (also the reference outputs).
    let reference = common::short_demo_reference();
    let need = du(reference);
    let need_mb = need.div_ceil(1 << 20);
    eprintln!("the run writes {need} bytes");

    let Some(fs) = mount_or_skip(need_mb + 4) else { return };
    // Space for a quarter of the run, then for 70 %: the disk fills up in different stages.
    for (level, share) in [0.25, 0.7].into_iter().enumerate() {
        let filler = fs.path().join("filler");
        let keep = (need as f64 * share) as u64;
        let (frag, avail) = statvfs(fs.path());
        std::fs::write(&filler, vec![0u8; (frag * avail).saturating_sub(keep) as usize]).unwrap();
        let out = fs.path().join(format!("run{level}"));

        let o = run(&out);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "expected a failed stage:\n{stderr}");
        let last =
            stderr.lines().rfind(|l| l.starts_with("error: ")).unwrap_or_else(|| panic!("no error line:\n{stderr}"));
        assert!(last.contains("No space left on device"), "{last}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        eprintln!("{:.0} % of the space: {last}", 100.0 * share);
        let temps: Vec<PathBuf> = files(&out)
            .into_iter()
            .filter(|p| neuromorph::atomic::is_atomic_temp_name(&p.file_name().unwrap().to_string_lossy()))
            .collect();
        assert!(temps.is_empty(), "temporary files left: {temps:?}");
        recorded_files_intact(&out);
        let unfinished: Vec<String> = manifest(&out)["stages"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|s| s["status"] != "complete")
            .map(|s| format!("{} {}: {}", s["name"], s["status"], s["error"]))
            .collect();
        assert_eq!(unfinished.len(), 1, "one stage failed, and the run stopped there: {unfinished:?}");
        // `failed`, or still `running` when the disk was too full to record the stage's end.
        assert!(unfinished[0].contains("failed") || unfinished[0].contains("running"), "{unfinished:?}");

        // Space again: the same command completes, reusing what was finished.
        std::fs::remove_file(&filler).unwrap();
        let o = run(&out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(stdout.lines().any(|l| l.contains("cached")), "nothing was reused:\n{stdout}");
        recorded_files_intact(&out);
        assert_eq!(outputs(&out), outputs(reference), "outputs differ from a run with enough space");
        std::fs::remove_dir_all(&out).unwrap();
    }
}

#[test]
fn read_only_run_folder_fails_before_any_stage() {
    let Some(fs) = mount_or_skip(4) else { return };
    let out = fs.path().join("run");
    std::fs::create_dir(&out).unwrap();
    fs.remount("ro");
    let t = std::time::Instant::now();
    let o = run(&out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    let line = stderr.lines().find(|l| l.starts_with("error: ")).unwrap_or_else(|| panic!("{stderr}"));
    assert!(line.contains("is not writable") && line.contains("Read-only file system"), "{line}");
    assert!(line.contains(&out.display().to_string()), "{line}");
    assert!(String::from_utf8_lossy(&o.stdout).is_empty(), "a stage ran");
    assert!(t.elapsed().as_secs_f64() < 5.0);
    fs.remount("rw");
    assert_eq!(files(&out).len(), 0);
}

/// (fragment size, available fragments) of the file system holding `p`.
fn statvfs(p: &Path) -> (u64, u64) {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(p.as_os_str().as_bytes()).unwrap();
    // SAFETY: statvfs(3) fills the zeroed struct we own from a NUL-terminated path.
    unsafe {
        let mut s: libc::statvfs = std::mem::zeroed();
        assert_eq!(libc::statvfs(c.as_ptr(), &mut s), 0);
        (s.f_frsize as u64, s.f_bavail as u64)
    }
}
