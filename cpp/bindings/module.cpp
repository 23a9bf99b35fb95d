// Thin nanobind layer over the C++ core: arrays in, arrays out, no logic of its own beyond
// shape checks and the loops of the batch forms (which run without the GIL).
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "servoarm/dynamics.hpp"
#include "servoarm/ik.hpp"
#include "servoarm/ik_ur.hpp"
#include "servoarm/kinematics.hpp"
#include "servoarm/simulator.hpp"
#include "single_calls.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace servoarm;

namespace {

using RowMajor4d = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;
using PoseArray = nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
using JointArray = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
template <std::size_t N>
using OutArray = nb::ndarray<nb::numpy, double, nb::ndim<N>>;

/// A new numpy array of the given shape, owning its buffer.
template <typename T, std::size_t N>
nb::ndarray<nb::numpy, T, nb::ndim<N>> new_array(const std::array<std::size_t, N>& shape) {
    std::size_t count = 1;
    for (auto s : shape) count *= s;
    T* data = new T[count == 0 ? 1 : count]();
    nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<T*>(p); });
    return nb::ndarray<nb::numpy, T, nb::ndim<N>>(data, N, shape.data(), owner);
}

Eigen::Isometry3d to_isometry(const Eigen::Matrix4d& m, const char* what) {
    if (!m.allFinite()) throw std::invalid_argument(std::string(what) + " has a non-finite entry");
    Eigen::Isometry3d t;
    t.matrix() = m;
    return t;
}

Eigen::Isometry3d pose_at(const PoseArray& poses, std::size_t k) {
    Eigen::Isometry3d t;
    t.matrix() = Eigen::Map<const RowMajor4d>(poses.data() + 16 * k);
    return t;
}

void check_poses(const PoseArray& poses) {
    if (poses.shape(1) != 4 || poses.shape(2) != 4)
        throw std::invalid_argument("poses must have shape (N, 4, 4), got (" + std::to_string(poses.shape(0)) + ", " +
                                    std::to_string(poses.shape(1)) + ", " + std::to_string(poses.shape(2)) + ")");
    for (std::size_t i = 0; i < poses.size(); ++i)
        if (!std::isfinite(poses.data()[i]))
            throw std::invalid_argument("pose " + std::to_string(i / 16) + " has a non-finite entry");
}

void check_joints(const JointArray& q, const char* what) {
    if (q.shape(1) != kJoints)
        throw std::invalid_argument(std::string(what) + " must have shape (N, 6), got (N, " +
                                    std::to_string(q.shape(1)) + ")");
    for (std::size_t i = 0; i < q.size(); ++i)
        if (!std::isfinite(q.data()[i]))
            throw std::invalid_argument(std::string(what) + " row " + std::to_string(i / kJoints) +
                                        " has a non-finite entry");
}

Vector6d joints_at(const JointArray& q, std::size_t k) { return Eigen::Map<const Vector6d>(q.data() + kJoints * k); }

DHChain make_chain(const Eigen::Matrix<double, 6, 4>& rows, const Eigen::Matrix4d& base, const Eigen::Matrix4d& tool) {
    if (!rows.allFinite()) throw std::invalid_argument("DH rows have a non-finite entry");
    std::array<DHRow, kJoints> r;
    for (int i = 0; i < kJoints; ++i) r[i] = DHRow{rows(i, 0), rows(i, 1), rows(i, 2), rows(i, 3)};
    return DHChain(r, to_isometry(base, "base"), to_isometry(tool, "tool"));
}

JointLimits make_limits(const Vector6d& lower, const Vector6d& upper) {
    for (int j = 0; j < kJoints; ++j)
        if (!(lower[j] <= upper[j]))
            throw std::invalid_argument("joint " + std::to_string(j + 1) + ": lower limit " + std::to_string(lower[j]) +
                                        " exceeds upper limit " + std::to_string(upper[j]));
    return JointLimits{lower, upper};
}

Vector6d checked_vector(const Vector6d& q, const char* what) {
    if (!q.allFinite()) throw std::invalid_argument(std::string(what) + " has a non-finite entry");
    return q;
}

using Values = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

const double* optional_targets(const std::optional<JointArray>& a, std::size_t n, const char* what) {
    if (!a) return nullptr;
    check_joints(*a, what);
    if (a->shape(0) != n) throw std::invalid_argument(std::string(what) + " must have as many rows as q_targets");
    return a->data();
}

/// All 8 branches of N poses for any closed-form solver (AnalyticIK, URIK, RefinedIK).
template <class Solver>
nb::tuple solve_batch_of(const Solver& ik, const PoseArray& poses, const JointArray& reference) {
    check_poses(poses);
    check_joints(reference, "reference");
    const std::size_t n = poses.shape(0);
    const std::size_t nref = reference.shape(0);
    if (nref != 1 && nref != n)
        throw std::invalid_argument("reference must have 1 or N = " + std::to_string(n) + " rows, got " +
                                    std::to_string(nref));
    auto q = new_array<double, 3>({n, 8, kJoints});
    auto status = new_array<std::uint8_t, 2>({n, 8});
    auto reach = new_array<std::uint8_t, 1>({n});
    double* qd = q.data();
    std::uint8_t* sd = status.data();
    std::uint8_t* rd = reach.data();
    {
        nb::gil_scoped_release release;
        IKSolutions sols;
        for (std::size_t k = 0; k < n; ++k) {
            ik.solve(pose_at(poses, k), joints_at(reference, nref == 1 ? 0 : k), sols);
            rd[k] = static_cast<std::uint8_t>(sols.reach);
            if (sols.reach != Reach::kReachable) {  // q stays zero
                for (int b = 0; b < 8; ++b) sd[8 * k + b] = kBranchUnreachable;
                continue;
            }
            for (int b = 0; b < 8; ++b) {
                Eigen::Map<Vector6d>(qd + (8 * k + b) * kJoints) = sols.branch[b].q;
                sd[8 * k + b] = sols.branch[b].status;
            }
        }
    }
    return nb::make_tuple(q, status, reach);
}

/// IK along a path with configuration continuity, for any closed-form solver.
template <class Solver>
nb::tuple track_of(const Solver& ik, const PoseArray& poses, const Vector6d& start, double max_step) {
    check_poses(poses);
    const std::size_t n = poses.shape(0);
    auto q = new_array<double, 2>({n, std::size_t(kJoints)});
    auto branch = new_array<std::uint8_t, 1>({n});
    auto status = new_array<std::uint8_t, 1>({n});
    std::vector<Eigen::Isometry3d> transforms(n);
    for (std::size_t k = 0; k < n; ++k) transforms[k] = pose_at(poses, k);
    std::size_t solved;
    {
        nb::gil_scoped_release release;
        solved = ik.track(transforms.data(), n, checked_vector(start, "start"), max_step, q.data(), branch.data(),
                          status.data());
    }
    return nb::make_tuple(q, branch, status, solved);
}

/// The methods every closed-form solver binds alike.
template <class Solver>
void bind_solver_methods(nb::class_<Solver>& cls) {
    cls.def("solve_batch", &solve_batch_of<Solver>, "poses"_a, "reference"_a,
            "All 8 branches for poses (N, 4, 4): returns q (N, 8, 6) rad, status (N, 8) bit flags and\n"
            "reach (N,) (0 reachable, 1 beyond reach, 2 inside reach, 3 inside the shoulder offset).\n"
            "Branch b has ARM = +1 if b & 4, ELBOW = +1 if b & 2, FLIP = +1 if b & 1, else -1.")
        .def("track", &track_of<Solver>, "poses"_a, "start"_a, "max_step"_a,
             "IK along a path with configuration continuity: returns q (N, 6) rad, branch (N,), status (N,)\n"
             "and the number of poses solved (the rest stay 0).");
}

}  // namespace

NB_MODULE(_core, m) {
    m.doc() =
        "servoarm C++ core: kinematics, IK, dynamics on Pinocchio, drive cascade and closed-loop simulator "
        "(SI units, DH joint angles).";

    nb::class_<DHChain>(m, "DHChain")
        .def(nb::new_(&make_chain), "rows"_a, "base"_a, "tool"_a,
             "rows: (6, 4) array of [a (m), d (m), alpha (rad), theta_offset (rad)];\n"
             "base: world -> DH frame 0 and tool: flange -> TCP, as 4x4 transforms.")
        .def(
            "tcp",
            [](const DHChain& c, const Vector6d& q) -> Eigen::Matrix4d {
                return c.tcp(checked_vector(q, "q")).matrix();
            },
            "q"_a, "TCP pose (4x4) for DH joint angles q (rad).")
        .def(
            "frames",
            [](const DHChain& c, const Vector6d& q) {
                const auto f = c.frames(checked_vector(q, "q"));
                auto out = new_array<double, 3>({f.size(), 4, 4});
                for (std::size_t i = 0; i < f.size(); ++i) Eigen::Map<RowMajor4d>(out.data() + 16 * i) = f[i].matrix();
                return out;
            },
            "q"_a, "World poses (8, 4, 4) of DH frames 0..6 and the TCP.")
        .def(
            "link",
            [](const DHChain& c, int i, double theta) -> Eigen::Matrix4d {
                if (i < 0 || i >= kJoints)
                    throw std::invalid_argument("link index " + std::to_string(i) + " not in 0..5");
                return c.link(i, theta).matrix();
            },
            "i"_a, "theta"_a, "Transform (4x4) of DH row i (0-based) at joint angle theta (rad).")
        .def(
            "jacobian",
            [](const DHChain& c, const Vector6d& q) -> Matrix6d { return c.jacobian(checked_vector(q, "q")); }, "q"_a,
            "Geometric Jacobian (6, 6) at the TCP, world frame: rows [v (m/s); w (rad/s)].")
        .def(
            "tcp_batch",
            [](const DHChain& c, const JointArray& q) {
                check_joints(q, "q");
                const std::size_t n = q.shape(0);
                auto out = new_array<double, 3>({n, 4, 4});
                double* dst = out.data();
                {
                    nb::gil_scoped_release release;
                    for (std::size_t k = 0; k < n; ++k)
                        Eigen::Map<RowMajor4d>(dst + 16 * k) = c.tcp(joints_at(q, k)).matrix();
                }
                return out;
            },
            "q"_a, "TCP poses (N, 4, 4) for joint vectors q (N, 6), rad.");

    m.def("analytic_ik_incompatibility", &analytic_ik_incompatibility, "chain"_a,
          "Empty string if the analytic IK handles the chain, else the reason.");

    m.def(
        "dead_zone_inverse",
        [](double backlash, const Values& y) {
            JointElasticity e;
            e.backlash = backlash;
            auto out = new_array<double, 1>({y.shape(0)});
            for (std::size_t k = 0; k < y.shape(0); ++k) out.data()[k] = e.dead_zone_inverse(y(k));
            return out;
        },
        "backlash"_a, "y"_a,
        "The spring deflections x [rad] with phi(x) = y (N,) of a joint with this total play [rad].");

    m.attr("WRIST_SINGULAR") = int(kWristSingular);
    m.attr("SHOULDER_SINGULAR") = int(kShoulderSingular);
    m.attr("ELBOW_SINGULAR") = int(kElbowSingular);
    m.attr("OUT_OF_LIMITS") = int(kOutOfLimits);
    m.attr("BRANCH_UNREACHABLE") = int(kBranchUnreachable);

    nb::class_<AnalyticIK> analytic_ik(m, "AnalyticIK");
    analytic_ik.def(
        "__init__",
        [](AnalyticIK* self, const DHChain& chain, const Vector6d& lower, const Vector6d& upper, double singular_tol,
           double reach_tol, double limits_tol) {
            new (self) AnalyticIK(chain, make_limits(lower, upper), IKTolerances{singular_tol, reach_tol, limits_tol});
        },
        "chain"_a, "lower"_a, "upper"_a, "singular_tol"_a = 1e-6, "reach_tol"_a = 1e-10, "limits_tol"_a = 1e-9);
    bind_solver_methods(analytic_ik);

    m.def("ur_ik_incompatibility", &ur_ik_incompatibility, "chain"_a,
          "Empty string if the UR closed form handles the chain, else the reason.");
    nb::class_<URIK> ur_ik(m, "URIK");
    ur_ik.def(
        "__init__",
        [](URIK* self, const DHChain& chain, const Vector6d& lower, const Vector6d& upper, double singular_tol,
           double reach_tol, double limits_tol) {
            new (self) URIK(chain, make_limits(lower, upper), IKTolerances{singular_tol, reach_tol, limits_tol});
        },
        "chain"_a, "lower"_a, "upper"_a, "singular_tol"_a = 1e-6, "reach_tol"_a = 1e-10, "limits_tol"_a = 1e-9,
        "Closed-form IK of the UR class (ARM = shoulder, ELBOW, FLIP = wrist flags).");
    bind_solver_methods(ur_ik);
    nb::class_<RefinedIK> refined_ik(m, "RefinedIK");
    refined_ik.def(
        "__init__",
        [](RefinedIK* self, const DHChain& chain, const DHChain& nominal, const std::string& kind,
           const Vector6d& lower, const Vector6d& upper, double tolerance, int max_iterations) {
            if (kind != "opw" && kind != "ur")
                throw std::invalid_argument("kind must be 'opw' or 'ur', got '" + kind + "'");
            new (self)
                RefinedIK(chain, nominal, kind == "ur" ? IKClass::kUR : IKClass::kOPW, make_limits(lower, upper),
                          IKTolerances{}, NumericIKOptions{max_iterations, tolerance, NumericIKOptions{}.damping});
        },
        "chain"_a, "nominal"_a, "kind"_a, "lower"_a, "upper"_a, "tolerance"_a = 1e-12,
        "max_iterations"_a = NumericIKOptions{}.max_iterations,
        "IK of a chain near a closed-form class: the closed form of `nominal` (kind 'opw' or 'ur')\n"
        "seeds Newton refinement on `chain` to `tolerance` (m and rad) on every branch.");
    bind_solver_methods(refined_ik);

    bind_single_calls(m);

    // The model's parts, bound field by field (SI units; the same names as in dynamics.hpp).
    nb::class_<BodyInertia>(m, "BodyInertia", "Mass properties of a rigid body, in the body's frame.")
        .def(nb::init<>())
        .def_rw("mass", &BodyInertia::mass, "[kg]")
        .def_rw("com", &BodyInertia::com, "centre of mass (3,) [m]")
        .def_rw("inertia", &BodyInertia::inertia, "inertia tensor (3, 3) about the centre of mass [kg m^2]");
    nb::class_<GearFriction>(m, "GearFriction",
                             "Gear friction at the motor side: offset + viscous w + (coulomb + stribeck "
                             "exp(-(w / stribeck_speed)^2)) tanh(w / smoothing_speed) + second_coulomb "
                             "tanh(w / second_smoothing_speed) [Nm] at motor speed w [rad/s].")
        .def(nb::init<>())
        .def_rw("viscous", &GearFriction::viscous, "[Nm s/rad]")
        .def_rw("coulomb", &GearFriction::coulomb, "[Nm]")
        .def_rw("stribeck", &GearFriction::stribeck, "extra breakaway torque [Nm]")
        .def_rw("stribeck_speed", &GearFriction::stribeck_speed, "[rad/s]")
        .def_rw("smoothing_speed", &GearFriction::smoothing_speed, "width of the smooth zero crossing [rad/s]")
        .def_rw("offset", &GearFriction::offset, "constant part [Nm]")
        .def_rw("second_coulomb", &GearFriction::second_coulomb, "[Nm]")
        .def_rw("second_smoothing_speed", &GearFriction::second_smoothing_speed, "[rad/s]")
        .def("max_slope", &GearFriction::max_slope, "The law's largest slope [Nm s/rad].")
        .def("torque", &GearFriction::torque, "w"_a, "Friction torque [Nm] at motor speed w [rad/s].");
    nb::class_<JointElasticity>(
        m, "JointElasticity", "The gear as a spring and damper with backlash between motor and link (elasticity.hpp).")
        .def(nb::init<>())
        .def_rw("stiffness", &JointElasticity::stiffness, "c [Nm/rad]; 0: a rigid joint")
        .def_rw("damping", &JointElasticity::damping, "d [Nm s/rad]")
        .def_rw("backlash", &JointElasticity::backlash, "the total play [rad]")
        .def_rw("link_feedback", &JointElasticity::link_feedback, "the position loop reads the link encoder")
        .def_rw("link_friction", &JointElasticity::link_friction,
                "the gear friction acts on the link side, at the link speed (else on the rotor)");
    nb::class_<Drive>(m, "Drive", "One axis drive: motor and gear (motor-side limits).")
        .def(nb::init<>())
        .def_rw("gear_ratio", &Drive::gear_ratio, "q_motor / q_joint")
        .def_rw("rotor_inertia", &Drive::rotor_inertia, "[kg m^2]")
        .def_rw("torque_constant", &Drive::torque_constant, "K_m [Nm/A]")
        .def_rw("max_current", &Drive::max_current, "[A]")
        .def_rw("max_torque", &Drive::max_torque, "motor side [Nm]")
        .def_rw("max_speed", &Drive::max_speed, "motor side [rad/s]")
        .def_rw("friction", &Drive::friction)
        .def_rw("elasticity", &Drive::elasticity);
    nb::enum_<SpringBalancer::Law>(m, "BalancerLaw")
        .value("linear", SpringBalancer::kLinear)
        .value("gas", SpringBalancer::kGas);
    nb::class_<SpringBalancer>(
        m, "SpringBalancer",
        "A spring (linear, or a gas-loaded cylinder) from a point on link 1 to a point on link 2 "
        "(axis 2).")
        .def(nb::init<>())
        .def_rw("enabled", &SpringBalancer::enabled)
        .def_rw("point_on_link1", &SpringBalancer::point_on_link1, "in DH frame 1 (3,) [m]")
        .def_rw("point_on_link2", &SpringBalancer::point_on_link2, "in DH frame 2 (3,) [m]")
        .def_rw("stiffness", &SpringBalancer::stiffness, "linear law [N/m]")
        .def_rw("free_length", &SpringBalancer::free_length, "linear law: length at zero force [m]")
        .def_rw("law", &SpringBalancer::law)
        .def_rw("piston_area", &SpringBalancer::piston_area, "gas law: effective piston area [m^2]")
        .def_rw("gas_volume", &SpringBalancer::gas_volume, "gas law: gas volume at reference_length [m^3]")
        .def_rw("reference_length", &SpringBalancer::reference_length, "gas law [m]")
        .def_rw("gas_charge", &SpringBalancer::gas_charge, "gas law: p V of the gas [J]")
        .def("tension", &SpringBalancer::tension, "length"_a, "The pulling force [N] at a length [m].");

    nb::class_<DynamicsModel>(m, "DynamicsModel",
                              "The immutable multi-body model of a robot; computations run in a Dynamics workspace.")
        .def(nb::init<const DHChain&, const std::array<BodyInertia, kJoints>&, const Eigen::Vector3d&,
                      const std::array<Drive, kJoints>&, const SpringBalancer&>(),
             "chain"_a, "links"_a, "gravity"_a, "drives"_a, "balancer"_a,
             "links: six BodyInertia (DH link i in DH frame i); gravity (3,) [m/s^2]; six Drive; a SpringBalancer.")
        // Copies: the model is immutable (and shared by workspaces on other threads).
        .def_prop_ro("links", &DynamicsModel::links, nb::rv_policy::copy, "six BodyInertia (a copy)")
        .def_prop_ro(
            "gravity", [](const DynamicsModel& d) -> Eigen::Vector3d { return d.gravity(); }, "(3,) [m/s^2] (a copy)")
        .def_prop_ro("drives", &DynamicsModel::drives, nb::rv_policy::copy, "six Drive (a copy)")
        .def_prop_ro("balancer", &DynamicsModel::balancer, nb::rv_policy::copy, "the SpringBalancer (a copy)")
        .def(
            "balancer_torque",
            [](const DynamicsModel& d, const Vector6d& q) -> Vector6d {
                return d.balancer_torque(checked_vector(q, "q"));
            },
            "q"_a, "Torque [Nm] of the spring balancer on the joints (only axis 2 is non-zero).");

    nb::class_<Dynamics>(m, "Dynamics", "A workspace on a DynamicsModel with a payload: one thread at a time.")
        .def(nb::init<const DynamicsModel&, const BodyInertia&>(), "model"_a, "payload"_a = BodyInertia{},
             nb::keep_alive<1, 2>(), "payload: a BodyInertia in the flange frame (DH frame 6); mass 0: none.")
        .def_prop_ro("payload", &Dynamics::payload, nb::rv_policy::copy, "the BodyInertia mounted (a copy)")
        .def(
            "inverse_dynamics",
            [](Dynamics& d, const Vector6d& q, const Vector6d& v, const Vector6d& a) -> Vector6d {
                return d.inverse_dynamics(checked_vector(q, "q"), checked_vector(v, "v"), checked_vector(a, "a"));
            },
            "q"_a, "v"_a, "a"_a, "Joint torques [Nm] for (q rad, v rad/s, a rad/s^2), link side.")
        .def(
            "forward_dynamics",
            [](Dynamics& d, const Vector6d& q, const Vector6d& v, const Vector6d& tau) -> Vector6d {
                return d.forward_dynamics(checked_vector(q, "q"), checked_vector(v, "v"), checked_vector(tau, "tau"));
            },
            "q"_a, "v"_a, "tau"_a, "Joint accelerations [rad/s^2] under joint torques [Nm], link side.")
        .def(
            "mass_matrix",
            [](Dynamics& d, const Vector6d& q) -> Matrix6d { return d.mass_matrix(checked_vector(q, "q")); }, "q"_a,
            "Joint-space mass matrix [kg m^2], link side.")
        .def(
            "holding_torque",
            [](Dynamics& d, const Vector6d& q) -> Vector6d { return d.holding_torque(checked_vector(q, "q")); }, "q"_a,
            "Joint torques [Nm] that hold the robot at q (gravity less balancer).")
        .def(
            "balancer_torque",
            [](const Dynamics& d, const Vector6d& q) -> Vector6d { return d.balancer_torque(checked_vector(q, "q")); },
            "q"_a)
        .def(
            "kinetic_energy",
            [](Dynamics& d, const Vector6d& q, const Vector6d& v) {
                return d.kinetic_energy(checked_vector(q, "q"), checked_vector(v, "v"));
            },
            "q"_a, "v"_a, "Kinetic energy [J] of the links (without rotors).")
        .def(
            "potential_energy",
            [](Dynamics& d, const Vector6d& q) { return d.potential_energy(checked_vector(q, "q")); }, "q"_a,
            "Gravity and spring potential energy [J].")
        .def(
            "motor_torque",
            [](Dynamics& d, const Vector6d& q, const Vector6d& v, const Vector6d& a) -> Vector6d {
                return d.motor_torque(checked_vector(q, "q"), checked_vector(v, "v"), checked_vector(a, "a"));
            },
            "q"_a, "v"_a, "a"_a, "Motor torques [Nm] at the gearbox inputs for joint motion (q, v, a).")
        .def(
            "forward_dynamics_motor",
            [](Dynamics& d, const Vector6d& q, const Vector6d& v, const Vector6d& tau) -> Vector6d {
                return d.forward_dynamics_motor(checked_vector(q, "q"), checked_vector(v, "v"),
                                                checked_vector(tau, "tau_motor"));
            },
            "q"_a, "v"_a, "tau_motor"_a, "Joint accelerations [rad/s^2] under motor torques [Nm].");

    // Seconds per call of a forward dynamics of `dyn`, timed in C++ over `calls` calls (benchmarks);
    // each call's input depends on the last result, so that none is optimised away.
    auto seconds_per_call = [](Dynamics& dyn, auto forward, const Vector6d& q, const Vector6d& v, const Vector6d& tau,
                               int calls) {
        if (calls < 1) throw std::invalid_argument("calls must be >= 1");
        checked_vector(q, "q"), checked_vector(v, "v"), checked_vector(tau, "tau");
        nb::gil_scoped_release release;
        Vector6d sink = Vector6d::Zero();
        const auto t0 = std::chrono::steady_clock::now();
        for (int i = 0; i < calls; ++i) sink += (dyn.*forward)(q, v, tau + 1e-12 * sink);
        const auto t1 = std::chrono::steady_clock::now();
        return std::chrono::duration<double>(t1 - t0).count() / calls + 0.0 * sink.sum();
    };
    m.def(
        "time_forward_dynamics_motor",
        [seconds_per_call](Dynamics& dyn, const Vector6d& q, const Vector6d& v, const Vector6d& tau, int calls) {
            return seconds_per_call(dyn, &Dynamics::forward_dynamics_motor, q, v, tau, calls);
        },
        "dynamics"_a, "q"_a, "v"_a, "tau"_a, "calls"_a,
        "Seconds per call of the motor-side forward dynamics (the chain's ABA with the rotor inertias as armature, "
        "and the gear friction), timed in C++ (benchmarks).");
    m.def(
        "time_forward_dynamics",
        [seconds_per_call](Dynamics& dyn, const Vector6d& q, const Vector6d& v, const Vector6d& tau, int calls) {
            return seconds_per_call(dyn, &Dynamics::forward_dynamics, q, v, tau, calls);
        },
        "dynamics"_a, "q"_a, "v"_a, "tau"_a, "calls"_a,
        "Seconds per call of the link-side forward dynamics (the chain's ABA, chain_dynamics.hpp: no rotors, no "
        "friction; "
        "the balancer torque if the robot has one), timed in C++ (benchmarks).");
    // The drive cascade and the closed loop, bound field by field (drive.hpp, simulator.hpp). The
    // controllers' sample times, current model and velocity feedforward come from SampleTimes and
    // SimulationOptions.
    nb::class_<PositionController>(m, "PositionController", "Position P controller (motor side).")
        .def(nb::init<>())
        .def_rw("K_v", &PositionController::K_v, "[1/s]")
        .def_rw("speed_limit", &PositionController::speed_limit, "|speed setpoint| limit [rad/s]; 0 = none");
    nb::class_<SpeedController>(m, "SpeedController", "Speed PI controller with a PT1 setpoint filter (motor side).")
        .def(nb::init<>())
        .def_rw("K_P", &SpeedController::K_P, "[Nm s/rad]")
        .def_rw("T_n", &SpeedController::T_n, "reset time [s]; 0 = P only")
        .def_rw("T_Gn", &SpeedController::T_Gn, "setpoint filter [s]; 0 = none")
        .def_rw("torque_limit", &SpeedController::torque_limit, "|torque| limit [Nm]; 0 = none");
    nb::class_<CurrentLoop>(m, "CurrentLoop",
                            "The current loop: its first-order equivalent, or an R-L motor with a PI.")
        .def(nb::init<>())
        .def_rw("K_m", &CurrentLoop::K_m, "torque constant [Nm/A]")
        .def_rw("T_Ei", &CurrentLoop::T_Ei, "equivalent time constant [s]")
        .def_rw("R", &CurrentLoop::R, "winding resistance [Ohm]")
        .def_rw("L", &CurrentLoop::L, "winding inductance [H]")
        .def_rw("k_e", &CurrentLoop::k_e, "back-EMF constant [V s/rad]")
        .def_rw("K_Pi", &CurrentLoop::K_Pi, "[V/A]")
        .def_rw("T_ni", &CurrentLoop::T_ni, "[s]")
        .def_rw("voltage_limit", &CurrentLoop::voltage_limit, "[V]");
    nb::class_<AxisCascade>(m, "AxisCascade", "The drive cascade of one axis.")
        .def(nb::init<>())
        .def_rw("position", &AxisCascade::position)
        .def_rw("speed", &AxisCascade::speed)
        .def_rw("current", &AxisCascade::current);
    nb::class_<SampleTimes>(m, "SampleTimes", "The controllers' sample times [s].")
        .def(nb::init<>())
        .def_rw("current", &SampleTimes::current, "T_Ai [s]")
        .def_rw("speed", &SampleTimes::speed, "T_An [s]")
        .def_rw("position", &SampleTimes::position, "T_Ax [s]");
    nb::class_<JointLimits>(m, "JointLimits", "Joint ranges [rad, DH angles].")
        .def(nb::new_([](const Vector6d& lower, const Vector6d& upper) { return make_limits(lower, upper); }),
             "lower"_a, "upper"_a)
        .def_rw("lower", &JointLimits::lower)
        .def_rw("upper", &JointLimits::upper);

    nb::enum_<SimulationOptions::Integrator>(m, "Integrator")
        .value("euler", SimulationOptions::kEuler)
        .value("rk4", SimulationOptions::kRK4);
    nb::enum_<CurrentLoop::Model>(m, "CurrentModel")
        .value("equivalent", CurrentLoop::kEquivalent)
        .value("explicit", CurrentLoop::kExplicit);
    nb::class_<SimulationOptions>(m, "SimulationOptions",
                                  "How to run the closed loop; see servoarm.drives.simulate.SimulationOptions.")
        .def(nb::init<>())
        .def_rw("integrator", &SimulationOptions::integrator)
        .def_rw("substeps", &SimulationOptions::substeps)
        .def_rw("log_every", &SimulationOptions::log_every)
        .def_rw("settle_time", &SimulationOptions::settle_time, "[s]")
        .def_rw("start_from_holding", &SimulationOptions::start_from_holding)
        .def_rw("current_model", &SimulationOptions::current_model)
        .def_rw("velocity_feedforward", &SimulationOptions::velocity_feedforward)
        .def_rw("torque_feedforward", &SimulationOptions::torque_feedforward)
        .def_rw("speed_feedforward_lead", &SimulationOptions::speed_feedforward_lead, "[s]")
        .def_rw("torque_feedforward_lead", &SimulationOptions::torque_feedforward_lead, "[s]")
        .def_rw("fine_interpolation", &SimulationOptions::fine_interpolation)
        .def_rw("max_substeps", &SimulationOptions::max_substeps)
        .def_prop_rw(
            "initial_deflection",
            [](const SimulationOptions& o) -> std::optional<Vector6d> {
                if (!o.preset_deflection) return std::nullopt;
                return Eigen::Map<const Vector6d>(o.initial_deflection.data());
            },
            [](SimulationOptions& o, const std::optional<Vector6d>& x) {
                o.preset_deflection = x.has_value();
                if (x) {
                    const Vector6d d = checked_vector(*x, "initial_deflection");
                    std::copy(d.data(), d.data() + kJoints, o.initial_deflection.begin());
                }
            },
            nb::arg("initial_deflection").none(),
            "theta - q [rad] of the elastic joints at the start (None: the springs carry the holding torques)");

    m.attr("TORQUE_LIMIT") = int(kTorqueLimit);
    m.attr("VOLTAGE_LIMIT") = int(kVoltageLimit);
    m.attr("SPEED_LIMIT") = int(kSpeedLimit);
    m.attr("JOINT_LIMIT") = int(kJointLimit);
    // The log's channels as numpy views of its buffers (no copy), `samples` rows; each keeps the
    // log alive.
    auto log_class = nb::class_<SimulationLog>(m, "SimulationLog",
                                               "The log of a run: t (n,) [s] and per-axis channels (n, 6); see "
                                               "servoarm.drives.simulate.SimulationResult for each channel's meaning.");
    log_class.def_ro("samples", &SimulationLog::samples)
        .def_ro("substeps", &SimulationLog::substeps, "the integration steps per T_Ai that were taken")
        .def_ro("error", &SimulationLog::error, "empty, or why the run stopped early")
        .def_ro("interrupted", &SimulationLog::interrupted)
        .def_prop_ro(
            "t",
            [](SimulationLog& log) {
                const std::size_t shape[1] = {log.samples};
                return nb::ndarray<nb::numpy, double, nb::ndim<1>>(log.t.data(), 1, shape, nb::handle());
            },
            nb::rv_policy::reference_internal);
    auto channel = [&log_class](const char* name, auto member) {
        log_class.def_prop_ro(
            name,
            [member](SimulationLog& log) {
                using T = typename std::remove_reference_t<decltype(log.*member)>::value_type;
                const std::size_t shape[2] = {log.samples, std::size_t(kJoints)};
                return nb::ndarray<nb::numpy, T, nb::ndim<2>>((log.*member).data(), 2, shape, nb::handle());
            },
            nb::rv_policy::reference_internal);
    };
    channel("q", &SimulationLog::q);
    channel("v", &SimulationLog::v);
    channel("a", &SimulationLog::a);
    channel("q_ref", &SimulationLog::q_ref);
    channel("following_error", &SimulationLog::following_error);
    channel("motor_torque", &SimulationLog::motor_torque);
    channel("current", &SimulationLog::current);
    channel("speed_ref", &SimulationLog::speed_ref);
    channel("motor_speed", &SimulationLog::motor_speed);
    channel("torque_command", &SimulationLog::torque_command);
    channel("saturation", &SimulationLog::saturation);
    // The channels of elastic joints (None without them).
    auto elastic_channel = [&log_class](const char* name, LogChannel<double> SimulationLog::* member) {
        using Channel = nb::ndarray<nb::numpy, double, nb::ndim<2>>;
        log_class.def_prop_ro(
            name,
            [member](SimulationLog& log) -> std::optional<Channel> {
                if (!log.elastic) return std::nullopt;
                const std::size_t shape[2] = {log.samples, std::size_t(kJoints)};
                return Channel((log.*member).data(), 2, shape, nb::handle());
            },
            nb::rv_policy::reference_internal);
    };
    elastic_channel("motor_angle", &SimulationLog::motor_angle);
    elastic_channel("motor_velocity", &SimulationLog::motor_velocity);
    elastic_channel("spring_torque", &SimulationLog::spring_torque);

    nb::class_<Simulator>(m, "Simulator", "The closed loop: six drive cascades against the multi-body model.")
        .def(nb::init<Dynamics&, const std::array<AxisCascade, kJoints>&, const SampleTimes&, const SimulationOptions&,
                      const JointLimits&>(),
             "dynamics"_a, "axes"_a, "times"_a, "options"_a, "limits"_a, nb::keep_alive<1, 2>(),
             "dynamics: the run's workspace (with its payload); axes: six AxisCascade. One run at a time per\n"
             "Simulator and per workspace: run() changes both (servoarm.drives.simulate makes a workspace per run).")
        .def(
            "run",
            [](Simulator& sim, const JointArray& q_targets, const std::optional<JointArray>& v_targets,
               const std::optional<JointArray>& a_targets, nb::object progress, const std::optional<JointArray>& wrench,
               const std::optional<JointArray>& motor_torque_feedforward) {
                check_joints(q_targets, "q_targets");
                const std::size_t n = q_targets.shape(0);
                const double* v = optional_targets(v_targets, n, "v_targets");
                const double* a = optional_targets(a_targets, n, "a_targets");
                const ProcessInputs inputs{optional_targets(wrench, n, "wrench"),
                                           optional_targets(motor_torque_feedforward, n, "motor_torque_feedforward")};
                // Every few samples: take the GIL, let Ctrl-C through, and tell `progress` (if given) the
                // simulated time; a Python exception there stops the run and is raised here.
                const ProgressFunction keep_going = [&progress](double t) {
                    nb::gil_scoped_acquire acquire;
                    if (PyErr_CheckSignals() != 0) return false;
                    if (progress.is_none()) return true;
                    try {
                        progress(t);
                    } catch (nb::python_error& e) {
                        e.restore();
                        return false;
                    }
                    return true;
                };
                SimulationLog log;
                {
                    nb::gil_scoped_release release;
                    log = sim.run(q_targets.data(), v, a, n, keep_going, inputs);
                }
                if (PyErr_Occurred()) throw nb::python_error();
                return log;
            },
            "q_targets"_a, "v_targets"_a.none() = nb::none(), "a_targets"_a.none() = nb::none(),
            "progress"_a = nb::none(), "wrench"_a.none() = nb::none(), "motor_torque_feedforward"_a.none() = nb::none(),
            "Run on joint targets (N, 6) at T_Ax [rad] (speeds and accelerations for the feedforward, optional);\n"
            "progress(t) is called every few samples. The process inputs (N, 6) on the targets' grid (optional):\n"
            "the wrench on the TCP [N, Nm] (world frame, moment about the TCP) and a motor torque feedforward\n"
            "[Nm]. Returns the SimulationLog.");

    m.def(
        "solve_numeric",
        [](const DHChain& chain, const Vector6d& lower, const Vector6d& upper, const Eigen::Matrix4d& pose,
           const Vector6d& q0, int max_iterations, double tolerance, double damping) {
            const NumericIKResult r =
                solve_numeric(chain, make_limits(lower, upper), to_isometry(pose, "pose"), checked_vector(q0, "q0"),
                              NumericIKOptions{max_iterations, tolerance, damping});
            return nb::make_tuple(r.q, r.converged, r.iterations, r.position_error, r.rotation_error);
        },
        "chain"_a, "lower"_a, "upper"_a, "pose"_a, "q0"_a, "max_iterations"_a = 200, "tolerance"_a = 1e-12,
        "damping"_a = 1e-3,
        "Damped least squares IK from q0: returns (q, converged, iterations, position_error m, rotation_error rad).");
}
