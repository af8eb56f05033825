fn main() {
    println!("cargo:rerun-if-changed=modelDescription.xml");
}
