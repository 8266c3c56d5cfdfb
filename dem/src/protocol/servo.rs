//! The plate servo: the plates move so that their normal force approaches the target
//! p A_plate, in preparation each on its own, in loading together (the post-tensioned rods).

use super::Protocol;
use crate::contact::rolling::Rolling;
use crate::shape::Shape;
use crate::walls::Group;

impl<S: Shape, R: Rolling> Protocol<S, R> {
    /// Plate velocity (into the sample) that the servo law asks for to correct the normal
    /// force `force` towards the target over `contacts` wall contacts: the plate moves
    /// alpha dF / (k_wall N_contacts) per step, capped at the plate speed limit.
    fn servo_speed(&self, force: f64, contacts: u32) -> f64 {
        let target = self.res.pressure * self.plate_area;
        let k = self.sys.wall(self.bottom).params.kn;
        let nc = contacts.max(1) as f64;
        let v = self.prep.max_plate_speed_m_s;
        (self.prep.servo_gain * (target - force) / (k * nc * self.sys.dt())).clamp(-v, v)
    }

    fn move_plates(&mut self, bottom_speed: f64, top_speed: f64) {
        let dt = self.sys.dt();
        let zb = self.sys.wall(self.bottom).z + bottom_speed * dt;
        let zt = self.sys.wall(self.top).z - top_speed * dt;
        self.sys.set_group_position(Group::PlateBottom, zb);
        self.sys.set_group_position(Group::PlateTop, zt);
    }

    /// Preparation servo: each plate to the target pressure on its own.
    pub(super) fn servo(&mut self) {
        let s = &self.sys;
        let vb = self.servo_speed(s.wall_normal(self.bottom), s.wall_contacts(self.bottom));
        let vt = self.servo_speed(s.wall_normal(self.top), s.wall_contacts(self.top));
        self.move_plates(vb, vt);
    }

    /// Loading servo: the plates keep the mean axial pressure, moving together as the device's
    /// post-tensioned rods make them; the piston's thrust passes to the plate it pushes towards.
    pub(super) fn servo_mean(&mut self) {
        let s = &self.sys;
        let force = 0.5 * (s.wall_normal(self.bottom) + s.wall_normal(self.top));
        let contacts = (s.wall_contacts(self.bottom) + s.wall_contacts(self.top)).div_ceil(2);
        let v = self.servo_speed(force, contacts);
        self.move_plates(v, v);
    }
}
