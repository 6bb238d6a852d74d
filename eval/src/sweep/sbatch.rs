//! `tofpipe sweep --emit-sbatch FILE ...`: the Slurm job array that runs
//! the same sweep in `N` shards (`--shard-count N`, default one task per
//! point): task `I` runs `tofpipe sweep ... --shard I/N --out DIR/shard-I`,
//! and `tofpipe sweep merge DIR/shard-* --out DIR` joins them afterwards.
//!
//! The script names `N` itself rather than reading
//! `SLURM_ARRAY_TASK_COUNT`, so resubmitting a few tasks
//! (`sbatch --array=2,5 FILE`) runs the same shards, each resuming where
//! it stopped.

use std::path::Path;

/// A word for `sh`: as it is when it has no special characters, else in
/// single quotes.
pub fn quote(s: &str) -> String {
    let plain = !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "_./=,:+-@%".contains(c));
    if plain { s.to_string() } else { format!("'{}'", s.replace('\'', r"'\''")) }
}

/// What the script runs.
pub struct Script<'a> {
    /// The tofpipe binary (absolute).
    pub bin: &'a Path,
    /// The folder the tasks run in (absolute): relative paths of the
    /// sweep are relative to it.
    pub cwd: &'a Path,
    /// `sweep`'s options without `--out`, `--shard`, `--shard-count` and
    /// `--emit-sbatch`.
    pub args: &'a [String],
    /// The parent of the shards' folders, as given.
    pub out: &'a Path,
    pub tasks: usize,
    pub points: usize,
    pub shape: String,
}

impl Script<'_> {
    /// The script's text.
    pub fn text(&self) -> String {
        let n = self.tasks;
        let out = self.out.display().to_string();
        let out_abs = self.cwd.join(self.out);
        let out_abs = out_abs.display().to_string();
        let directive_ok = |s: &str| !s.chars().any(|c| c.is_whitespace() || "'\"%\\".contains(c));
        let mut t = String::new();
        t += "#!/bin/bash\n";
        t += &format!("# tofpipe sweep as a Slurm job array: the grid of {} points ({}) in {n} shards;\n", self.points, self.shape);
        t += &format!("# task I runs shard I/{n} (the points k with k mod {n} = I) into {out}/shard-I.\n");
        t += "#\n";
        t += "#   submit:  sbatch THIS_FILE      (sbatch --wait THIS_FILE waits for every task)\n";
        t +=
            &format!("#   then:    {} sweep merge {}/shard-* --out {}\n", quote(&self.bin.display().to_string()), quote(&out), quote(&out));
        t += "#\n";
        t += "# A task that failed or was cancelled resumes where it stopped when it is\n";
        t += "# submitted again (sbatch --array=I THIS_FILE); merge names any point missing.\n";
        t += "#SBATCH --job-name=tofpipe-sweep\n";
        t += &format!("#SBATCH --array=0-{}\n", n - 1);
        t += "#SBATCH --ntasks=1\n";
        let cwd = self.cwd.display().to_string();
        if directive_ok(&cwd) {
            t += &format!("#SBATCH --chdir={cwd}\n");
        }
        if directive_ok(&out_abs) {
            t += &format!("#SBATCH --output={out_abs}/slurm-%A_%a.out\n");
        } else {
            t += "# (the tasks' logs go to the submit folder: the output folder's path has characters #SBATCH cannot take)\n";
        }
        t += "# More cores per task (the renderer uses them all): add a line #SBATCH --cpus-per-task=C\n";
        t += "set -euo pipefail\n";
        t += &format!("cd {}\n", quote(&cwd));
        t += "if [ -n \"${SLURM_CPUS_PER_TASK:-}\" ]; then export RAYON_NUM_THREADS=\"$SLURM_CPUS_PER_TASK\"; fi\n";
        t += "task=\"${SLURM_ARRAY_TASK_ID:?not a task of a Slurm job array: submit this file with sbatch}\"\n";
        let mut cmd = vec![quote(&self.bin.display().to_string()), "sweep".into()];
        cmd.extend(self.args.iter().map(|a| quote(a)));
        t += &format!("exec {} \\\n    --shard \"$task/{n}\" --out {}/shard-\"$task\"\n", cmd.join(" "), quote(&out));
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting_and_array_line() {
        assert_eq!(quote("scenes/t.toml"), "scenes/t.toml");
        assert_eq!(quote("a b"), "'a b'");
        assert_eq!(quote("it's"), r"'it'\''s'");
        assert_eq!(quote("x=[1,2]"), "'x=[1,2]'");
        let args = vec!["--scene".to_string(), "s.toml".into(), "--param".into(), "a=1,2".into()];
        let s = Script {
            bin: Path::new("/bin/tofpipe"),
            cwd: Path::new("/w"),
            args: &args,
            out: Path::new("out/sw"),
            tasks: 4,
            points: 8,
            shape: "2 x 4".into(),
        };
        let t = s.text();
        assert!(t.contains("#SBATCH --array=0-3\n"), "{t}");
        assert!(t.contains("#SBATCH --output=/w/out/sw/slurm-%A_%a.out\n"), "{t}");
        assert!(
            t.contains("exec /bin/tofpipe sweep --scene s.toml --param a=1,2 \\\n    --shard \"$task/4\" --out out/sw/shard-\"$task\"\n"),
            "{t}"
        );
        assert!(t.contains("sweep merge out/sw/shard-* --out out/sw"), "{t}");
    }
}
