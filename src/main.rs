fn main() {
    println!("arrest");
}
