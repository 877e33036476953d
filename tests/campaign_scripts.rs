//! What a campaign run and `campaign submit` derive from their command
//! line, in the library (`biodyn::campaign::{items, slurm}`): shards and
//! their file names, and the Slurm scripts, byte for byte as the
//! coordinator wrote them before they moved there.

use biodyn::campaign::items::{journal_name, lock_name, Shard};
use biodyn::campaign::slurm::Scripts;
use std::path::Path;

#[test]
fn shards_parse_only_within_their_count_and_name_their_files() {
    assert_eq!(
        "2/3".parse::<Shard>().unwrap(),
        Shard { index: 2, count: 3 }
    );
    for bad in ["0/3", "4/3", "1/0", "1", "a/b", "1/2/3", "-1/2"] {
        let e = bad.parse::<Shard>().unwrap_err().to_string();
        assert_eq!(e, format!("--shard {bad}: expected I/N with 1 ≤ I ≤ N"));
    }
    let s = Some(Shard { index: 1, count: 2 });
    assert_eq!(lock_name(s), "campaign.shard-1-of-2.lock");
    assert_eq!(journal_name(s), "journal.shard-1-of-2.log");
    assert_eq!(lock_name(None), "campaign.lock");
    assert_eq!(journal_name(None), "journal.log");
}

/// The expected text is the old `coordinator/src/campaign.rs` format with
/// these values filled in (a path with a quote in it, quoted for bash).
#[test]
fn slurm_scripts_are_the_text_submit_wrote() {
    let s = Scripts {
        exe: Path::new("/opt/it's/coordinator"),
        plan: Path::new("/c/plan.toml"),
        dir: Path::new("/c/dir"),
        output: Path::new("/c/dir/slurm"),
        tasks: 3,
        cpus_per_task: 2,
        some_failed: 4,
    };
    let run = "'/opt/it'\\''s/coordinator' campaign run '/c/plan.toml' --dir '/c/dir'";
    assert_eq!(
        s.array(),
        format!(
            "#!/bin/bash\n#SBATCH --job-name=biodyn-campaign\n#SBATCH --array=1-3\n\
             #SBATCH --cpus-per-task=2\n#SBATCH --output=/c/dir/slurm/task-%A_%a.out\n\
             #SBATCH --open-mode=append\n#SBATCH --requeue\n\
             {run} --shard \"$SLURM_ARRAY_TASK_ID/3\" --workers \"$SLURM_CPUS_PER_TASK\"\n\
             rc=$?\n[ \"$rc\" -eq 4 ] && exit 0\nexit \"$rc\"\n"
        )
    );
    assert_eq!(
        s.merge(),
        format!(
            "#!/bin/bash\n#SBATCH --job-name=biodyn-campaign-merge\n\
             #SBATCH --cpus-per-task=2\n#SBATCH --output=/c/dir/slurm/merge-%j.out\n\
             {run} --workers \"$SLURM_CPUS_PER_TASK\"\n\
             rc=$?\n[ \"$rc\" -eq 4 ] && exit 0\nexit \"$rc\"\n"
        )
    );
}
