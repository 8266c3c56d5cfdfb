//! `psd-fit serve-opensees` spoken to as OpenSees' genericClient speaks (11 int32 sizes, then
//! messages of m doubles), without OpenSees: the forces are the law's on the committed
//! displacements whatever trials come between, the stiffness and damping replies have the
//! element's form, and a client that is not a genericClient gets an error, not a hang.
//! tests/opensees.rs runs the real client.

mod common;
use common::{bin, tmp};

use fit::calibrate::LawFile;
use fit::law::Conditions;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Stdio};

const M: usize = 256;

fn start(law: &std::path::Path) -> (Child, TcpStream) {
    let mut child = bin()
        .arg("serve-opensees")
        .arg(law)
        .args(["--p-mpa", "1", "--radius-mm", "30", "--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap()
        .to_string();
    (child, TcpStream::connect(addr).unwrap())
}

fn send(s: &mut TcpStream, msg: &[f64]) {
    let mut v = vec![0.0; M];
    v[..msg.len()].copy_from_slice(msg);
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_ne_bytes()).collect();
    s.write_all(&bytes).unwrap();
}

fn recv(s: &mut TcpStream) -> Vec<f64> {
    let mut b = vec![0u8; 8 * M];
    s.read_exact(&mut b).unwrap();
    b.chunks_exact(8)
        .map(|c| f64::from_ne_bytes(c.try_into().unwrap()))
        .collect()
}

fn sizes(n: i32) -> Vec<u8> {
    let ids = [n, n, n, 0, 1, 0, 0, 0, n, 0, M as i32];
    ids.iter().flat_map(|x| x.to_ne_bytes()).collect()
}

/// Two nodes, d = u_2 - u_1: trial, force, tangent, commit per sample, with a Newton-like
/// overshoot before each converged trial; the committed forces are `simulate`'s.
#[test]
fn forces_are_the_law_on_the_committed_history() {
    let path = std::path::PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/law/default.json"
    ));
    let law = LawFile::from_json(&std::fs::read_to_string(&path).unwrap(), "default")
        .unwrap()
        .law;
    let c = Conditions {
        pressure: 1e6,
        radius: 0.03,
    };
    let (mut child, mut s) = start(&path);
    s.write_all(&sizes(2)).unwrap();
    send(&mut s, &[12.0]);
    let k0 = recv(&mut s);
    assert!(k0[0] > 0.0 && k0[1] == -k0[0] && k0[2] == -k0[0] && k0[3] == k0[0]);
    let u: Vec<f64> = (0..=600)
        .map(|k| 0.05 * (2.0 * std::f64::consts::PI * k as f64 / 200.0).sin())
        .collect();
    let ours = law.simulate(&c, &u, None);
    let base = 0.01; // node 1 displaced too: only u_2 - u_1 matters
    for (k, &uk) in u.iter().enumerate().skip(1) {
        send(&mut s, &[3.0, base, base + uk + 0.004]);
        send(&mut s, &[3.0, base, base + uk]);
        send(&mut s, &[10.0]);
        let q = recv(&mut s);
        // u_2 - u_1 differs from u by the round-off of adding the base
        let tol = 1e-9 * ours[k].abs() + 1e-6;
        assert!(
            (q[1] - ours[k]).abs() <= tol && q[0] == -q[1],
            "sample {k}: {q:?} vs {}",
            ours[k]
        );
        send(&mut s, &[13.0]);
        let kt = recv(&mut s);
        // dz/du reaches (1 + |z|^n (beta - gamma)) / u_y <= 2 beta / u_y on unloading, so
        // dF/du <= 2 beta Phi_max k0 (k0 = Q M(0) / u_y, M <= M(0)), with a tenth for the
        // slope of Phi_u and M times z
        let phi_max = law
            .phi
            .coefficients
            .iter()
            .chain(law.phi_toward.iter().flat_map(|t| t.coefficients.iter()))
            .fold(1.0f64, |m, &c| m.max(c));
        let bound = 1.1 * 2.0 * law.beta * phi_max * k0[0];
        assert!(
            kt[0].is_finite() && kt[0].abs() <= bound,
            "sample {k}: tangent {} above {bound}",
            kt[0]
        );
        assert_eq!(kt[3], kt[0]);
        send(&mut s, &[5.0]);
    }
    send(&mut s, &[14.0]);
    assert_eq!(
        &recv(&mut s)[..4],
        &[0.0; 4],
        "the default law has no viscous term"
    );
    send(&mut s, &[99.0]);
    assert!(child.wait().unwrap().success());
}

/// Three basic DOFs (no damper has them) or a closed connection before the sizes: an error
/// naming the fix, exit 2, no hang.
#[test]
fn a_client_that_is_not_a_damper_is_refused() {
    let dir = tmp("serve");
    let law = dir.join("law.json");
    std::fs::write(&law, common::good_law().to_string()).unwrap();
    let (mut child, mut s) = start(&law);
    s.write_all(&sizes(3)).unwrap();
    let status = child.wait().unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(
        err.contains("3 basic DOFs") && err.contains("-dof"),
        "{err}"
    );
    let (mut child, s) = start(&law);
    drop(s);
    assert_eq!(child.wait().unwrap().code(), Some(2));
}
