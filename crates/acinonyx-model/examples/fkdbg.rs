fn main() {
    let p = std::env::args().nth(1).unwrap();
    let gt: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    let sk = acinonyx_model::cheetah24(&std::env::args().nth(2).unwrap());
    for k in 0..gt["x"].as_array().unwrap().len() {
    let q: Vec<f64> = gt["x"][k].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let m: Vec<[f64; 3]> = sk.markers(&q);
    for (l, pp) in gt["positions"][k].as_array().unwrap().iter().enumerate() {
        let d: Vec<f64> = (0..3).map(|a| m[l][a] - pp[a].as_f64().unwrap()).collect();
        if d.iter().any(|x| !(x.abs() < 1e-6)) { println!("frame {k} {:>14} {:9.5} {:9.5} {:9.5}", sk.markers[l].name, d[0], d[1], d[2]); }
    }
    if k != 0 { continue; }
    let e = sk.absolute_euler(&q);
    let q54: Vec<f64> = gt["q"][k].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    for (i, l) in sk.links.iter().enumerate() { println!("{:>6} {:8.4} {:8.4} {:8.4}", l.name, e[i][0], e[i][1], e[i][2]); }
    println!("{:?}", &q54[..]);
    }
}
