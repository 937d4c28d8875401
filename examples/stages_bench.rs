//! Stage benchmark as JSON lines until `granular bench stages --json` is wired in main.rs:
//! `cargo run --release --example stages_bench [N,N,...] [threads,threads,...]`
//! (defaults: stages::bench::DEFAULT_NS and 1,2). Notes go to stderr.

use granular::stages::bench;

fn list(arg: Option<String>, default: &[usize]) -> Vec<usize> {
    arg.map(|s| {
        s.split(',')
            .map(|x| x.trim().parse().expect("a number"))
            .collect()
    })
    .unwrap_or_else(|| default.to_vec())
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let ns = list(args.next(), &bench::DEFAULT_NS);
    let threads = list(args.next(), &[1, 2]);
    let rep = bench::run(&ns, &threads)?;
    for r in &rep.rows {
        println!("{}", r.json());
    }
    for n in &rep.notes {
        eprintln!("note: {n}");
    }
    Ok(())
}
