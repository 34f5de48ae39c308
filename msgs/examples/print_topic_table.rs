//! Prints the README topic table (paste it between the topic-table markers of README.md).
fn main() {
    println!("<!-- topic-table:begin -->");
    print!("{}", fly_msgs::topics::markdown_table());
    println!("<!-- topic-table:end -->");
}
