//! The README's variable table is the one generated from modelDescription.xml.

#[test]
fn readme_variable_table_matches_model_description() {
    let root = crate::support::root();
    let (_, md) = xtask::read_model_description(&root).unwrap();
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let regenerated = xtask::readme_with_table(&readme, &md).unwrap();
    assert!(regenerated == readme, "README.md's variable table is out of date: run `make readme`");
}
