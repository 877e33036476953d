//! Content hashes (SHA-256, hex): a dataset directory, a file, a string.

use sha2::{Digest, Sha256};
use std::io;
use std::path::Path;

/// Hex SHA-256 of `bytes`.
pub fn bytes(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// Hex SHA-256 of the file at `path`.
pub fn file(path: &Path) -> io::Result<String> {
    Ok(bytes(&std::fs::read(path)?))
}

/// Hex SHA-256 of a directory's content: every regular file below it, in
/// byte order of the relative paths, as (path, length, bytes). Renaming or
/// moving the directory keeps the hash; editing, adding or removing a file
/// changes it.
pub fn directory(dir: &Path) -> io::Result<String> {
    let mut files = Vec::new();
    collect(dir, Path::new(""), &mut files)?;
    files.sort();
    let mut h = Sha256::new();
    for rel in files {
        let data = std::fs::read(dir.join(&rel))?;
        let name = rel.to_string_lossy();
        h.update((name.len() as u64).to_le_bytes());
        h.update(name.as_bytes());
        h.update((data.len() as u64).to_le_bytes());
        h.update(&data);
    }
    Ok(hex(&h.finalize()))
}

fn collect(root: &Path, rel: &Path, out: &mut Vec<std::path::PathBuf>) -> io::Result<()> {
    for e in std::fs::read_dir(root.join(rel))? {
        let e = e?;
        let path = rel.join(e.file_name());
        let kind = e.file_type()?;
        if kind.is_dir() {
            collect(root, &path, out)?;
        } else if kind.is_file() {
            out.push(path);
        }
    }
    Ok(())
}

fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_abc_matches_fips_180_2() {
        // FIPS 180-2, appendix B.1.
        assert_eq!(
            bytes(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn directory_hash_follows_content_not_location() {
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        for d in [a.path(), b.path()] {
            std::fs::create_dir(d.join("sub")).unwrap();
            std::fs::write(d.join("x.csv"), "1,2\n").unwrap();
            std::fs::write(d.join("sub/y"), "z").unwrap();
        }
        let ha = directory(a.path()).unwrap();
        assert_eq!(ha, directory(b.path()).unwrap());
        std::fs::write(b.path().join("x.csv"), "1,3\n").unwrap();
        assert_ne!(ha, directory(b.path()).unwrap());
        std::fs::write(b.path().join("x.csv"), "1,2\n").unwrap();
        std::fs::rename(b.path().join("sub/y"), b.path().join("sub/w")).unwrap();
        assert_ne!(ha, directory(b.path()).unwrap());
    }
}
