//! `psd-fit serve-opensees`: the whole law inside an OpenSees model, for any displacement
//! history, through OpenSees' own `genericClient` element.
//!
//! No OpenSees material or combination of them makes Q Phi_u(|u|/R) M(s) z: every rate-
//! independent material there has a strength that depends on the plastic history, not on
//! the absolute position |u|, so a per-amplitude BoucWen card (`psd-fit export`) can match
//! the energy of one amplitude but not the peak at the stroke ends. `genericClient` asks
//! a process over TCP for the element's force and stiffness at each trial displacement;
//! this command is that process, with the law's own integrator ([`fit::element`]).
//!
//! Protocol (OpenSees `GenericClient` + `TCP_Socket`, native byte order): on connection the
//! client sends 11 int32 sizes (0: basic DOFs n, 10: the message length m in doubles); then
//! each message is m doubles, the first an action: 3 set trial response (d[n], v[n], a[n],
//! t), 5 commit, 10 get force (reply q[n]), 12 initial stiffness, 13 tangent stiffness, 14
//! damping, 15 mass (reply an n x n matrix, column major), 99 end. Replies are m doubles.
//! With n = 2 (`-node i j -dof k -dof k`) the deformation is d = u_j - u_i, the forces are
//! (-F, F); with n = 1 (`-node j -dof k`, the other end fixed) d = u_j.

use crate::fitcli::{design_conditions, read_law};
use fit::element::LawElement;
use fit::law::{Conditions, DamperLaw};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct ServeArgs {
    law: PathBuf,
    /// Sand pressure (MPa; default: the smallest of the calibration data).
    #[arg(long)]
    p_mpa: Option<f64>,
    /// Sphere radius (mm; default: the calibration data's).
    #[arg(long)]
    radius_mm: Option<f64>,
    /// TCP port to listen on; 0 picks a free one. The first line on standard output is
    /// `listening on HOST:PORT`.
    #[arg(long, default_value_t = 8090)]
    port: u16,
    /// Address to listen on (127.0.0.1: this machine only).
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// Dampers to serve: one `genericClient` element, one connection each, all with this law
    /// at this p and R. The command ends when all have ended.
    #[arg(long, default_value_t = 1)]
    connections: u32,
}

const SET_TRIAL: f64 = 3.0;
const COMMIT: f64 = 5.0;
const GET_FORCE: f64 = 10.0;
const INITIAL_STIFF: f64 = 12.0;
const TANGENT_STIFF: f64 = 13.0;
const DAMP: f64 = 14.0;
const MASS: f64 = 15.0;
const END: f64 = 99.0;

pub fn run_serve(a: ServeArgs) -> Result<(), String> {
    let file = read_law(&a.law)?;
    let c = design_conditions(&file, a.p_mpa, a.radius_mm)?;
    if !(1..=1000).contains(&a.connections) {
        return Err(format!(
            "--connections {}: give 1 to 1000 (one per damper element)",
            a.connections
        ));
    }
    for w in file.envelope_warnings(&c, file.validity.u0_mm.max * 1e-3, None, 1) {
        eprintln!("warning: {w}");
    }
    let listener = TcpListener::bind((a.host.as_str(), a.port))
        .map_err(|e| format!("--host {} --port {}: cannot listen: {e}", a.host, a.port))?;
    let addr = listener.local_addr().map_err(|e| e.to_string())?;
    println!("listening on {addr}");
    std::io::stdout().flush().map_err(|e| e.to_string())?;
    eprintln!(
        "psd-fit serve-opensees: the law at p = {} MPa, R = {} mm; in OpenSees (Python):\n  \
         ops.element('genericClient', TAG, '-node', I, J, '-dof', DOF, '-dof', DOF, \
         '-server', {}, '{}')",
        c.pressure / 1e6,
        c.radius * 1e3,
        addr.port(),
        addr.ip()
    );
    let u_max = file.validity.u0_mm.max * 1e-3;
    let law = &file.law;
    std::thread::scope(|s| {
        let mut served = Vec::new();
        for k in 0..a.connections {
            let (stream, peer) = listener
                .accept()
                .map_err(|e| format!("accepting damper {}: {e}", k + 1))?;
            served.push(s.spawn(move || {
                serve(stream, law, &c, u_max).map_err(|e| format!("damper {} ({peer}): {e}", k + 1))
            }));
        }
        served
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err("a damper thread panicked".into()))
            })
            .collect::<Result<Vec<()>, String>>()
            .map(|_| ())
    })
}

/// One genericClient connection, until action 99 or the client closes the connection.
fn serve(mut s: TcpStream, law: &DamperLaw, c: &Conditions, u_max: f64) -> Result<(), String> {
    s.set_nodelay(true).map_err(|e| e.to_string())?;
    let mut sizes = [0u8; 44];
    s.read_exact(&mut sizes)
        .map_err(|e| format!("reading the element's sizes: {e}"))?;
    let size = |k: usize| i32::from_ne_bytes(sizes[4 * k..4 * k + 4].try_into().unwrap());
    let (n, m) = (size(0), size(10));
    if !(n == 1 || n == 2) {
        return Err(format!(
            "the element has {n} basic DOFs: give one DOF on each of the two nodes \
             (-node I J -dof K -dof K) or one node (-node J -dof K)"
        ));
    }
    let (n, m) = (n as usize, m as usize);
    if !(1 + 3 * n + 1..=4096).contains(&m) {
        return Err(format!("message length {m} doubles: not a genericClient's"));
    }
    let mut element = LawElement::new(law, c);
    let mut msg = vec![0.0f64; m];
    let mut bytes = vec![0u8; 8 * m];
    let mut out = vec![0u8; 8 * m];
    let mut warned = false;
    loop {
        let read = s.read_exact(&mut bytes);
        quick_ack(&s);
        match read {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(e.to_string()),
        }
        for (x, b) in msg.iter_mut().zip(bytes.chunks_exact(8)) {
            *x = f64::from_ne_bytes(b.try_into().unwrap());
        }
        let d = if n == 2 { msg[2] - msg[1] } else { msg[1] };
        let reply: Option<Reply> = match msg[0] {
            SET_TRIAL => {
                if !d.is_finite() {
                    // the client cannot be told "no"; NaN makes its Newton fail loudly
                    eprintln!("error: trial deformation {d}: the analysis has diverged");
                }
                if d.abs() > u_max * (1.0 + 1e-9) && !warned {
                    eprintln!(
                        "warning: deformation {:.1} mm beyond the law's data (u0 up to {:.1} \
                         mm): the law extrapolates",
                        d * 1e3,
                        u_max * 1e3
                    );
                    warned = true;
                }
                element.set_trial(d);
                None
            }
            COMMIT => {
                element.commit();
                None
            }
            GET_FORCE => Some(forces(n, element.force())),
            INITIAL_STIFF => Some(matrix(n, element.initial_tangent())),
            TANGENT_STIFF => Some(matrix(n, element.tangent())),
            DAMP => Some(matrix(n, law.viscous_c_ns_per_m)),
            MASS => Some(matrix(n, 0.0)),
            END => return Ok(()),
            other => return Err(format!("action {other}: not one a genericClient sends")),
        };
        if let Some((values, len)) = reply {
            out.fill(0);
            for (b, x) in out.chunks_exact_mut(8).zip(&values[..len]) {
                b.copy_from_slice(&x.to_ne_bytes());
            }
            s.write_all(&out).map_err(|e| e.to_string())?;
        }
    }
}

/// A reply's leading values (at most a 2 x 2 matrix) and how many there are; the rest of the
/// message is zeros.
type Reply = ([f64; 4], usize);

/// Basic forces: F on the second node and -F on the first (d = u_j - u_i).
fn forces(n: usize, f: f64) -> Reply {
    if n == 2 {
        ([-f, f, 0.0, 0.0], 2)
    } else {
        ([f, 0.0, 0.0, 0.0], 1)
    }
}

/// k [[1, -1], [-1, 1]] for two nodes, k for one.
fn matrix(n: usize, k: f64) -> Reply {
    if n == 2 {
        ([k, -k, -k, k], 4)
    } else {
        ([k, 0.0, 0.0, 0.0], 1)
    }
}

/// Acknowledge at once. The client writes with Nagle's algorithm on (its TCP_Socket sets no
/// TCP_NODELAY), so its request after a set-trial message waits for our ACK of that message;
/// with delayed ACKs every step of the analysis waited about 14 ms a message (measured: 728
/// messages in 10 s). Linux clears the flag after each read, hence once per read.
#[cfg(target_os = "linux")]
fn quick_ack(s: &TcpStream) {
    use std::os::fd::AsRawFd;
    let one: libc::c_int = 1;
    // SAFETY: a valid socket descriptor and a c_int option value of the stated size.
    unsafe {
        libc::setsockopt(
            s.as_raw_fd(),
            libc::IPPROTO_TCP,
            libc::TCP_QUICKACK,
            &one as *const libc::c_int as *const libc::c_void,
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
    }
}

#[cfg(not(target_os = "linux"))]
fn quick_ack(_: &TcpStream) {}
