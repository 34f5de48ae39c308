//! Prints every registered type with its RIHS01 hash and DDS type name.
fn main() {
    for t in fly_msgs::registry() {
        println!("{:<40} {} {}", t.type_name, t.type_hash(), t.dds_type_name);
    }
}
