// Single calls from Python at the cost of the binding itself: FK, Jacobian and IK of one joint
// vector or pose, and the check of a Pose's parts, each reading plain numpy float64 arrays (any
// strides) and checking them here, in one call. Anything else (lists, other dtypes or shapes,
// None, values that fail a check) gives None: the Python caller then calls again with what
// numpy makes of it (servoarm.kinematics.poses.as_plain_float64), and otherwise takes its
// general path, which raises the one clear error. So every check here must be
// at least as strict as Python's (servoarm.model.robot.checked_joints and checked_poses,
// servoarm.kinematics.poses.check_rotation); where a value is close to a tolerance, the
// stricter check here only sends it down the general path.
#include "single_calls.hpp"

#include <cmath>
#include <cstddef>
#include <initializer_list>
#include <utility>

#include <nanobind/eigen/dense.h>
#include <nanobind/ndarray.h>

#include "servoarm/ik.hpp"
#include "servoarm/ik_ur.hpp"
#include "servoarm/kinematics.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace servoarm {
namespace {

using Vector3 = nb::ndarray<const double, nb::shape<3>, nb::device::cpu>;
using Matrix3 = nb::ndarray<const double, nb::shape<3, 3>, nb::device::cpu>;
using Matrix4 = nb::ndarray<const double, nb::shape<4, 4>, nb::device::cpu>;
using Joints = nb::ndarray<const double, nb::shape<6>, nb::device::cpu>;
using Out = nb::ndarray<nb::numpy, double>;

/// A new numpy array of doubles of the given shape, owning its buffer.
Out new_array(std::initializer_list<std::size_t> shape) {
    std::size_t size = 1;
    for (const std::size_t n : shape) size *= n;
    auto* data = new double[size];
    nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<double*>(p); });
    return Out(data, shape.size(), shape.begin(), owner);
}

/// q as 6 finite joint angles of magnitude at most max_angle [rad], if it is a float64 array (6,).
bool read_joints(nb::handle h, double max_angle, Vector6d& q) {
    Joints a;
    if (!nb::try_cast(h, a, false)) return false;
    const auto v = a.view();
    for (int j = 0; j < kJoints; ++j) {
        q[j] = v(j);
        if (!(std::abs(q[j]) <= max_angle)) return false;  // also NaN
    }
    return true;
}

/// r (3x3 view) is finite with entries of magnitude at most 1 + tol, orthonormal to tol
/// (max |r^T r - I|) and of determinant > 0: servoarm.kinematics.poses.check_rotation.
template <typename View>
bool proper_rotation(const View& v, double tol, Eigen::Matrix3d& r) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            r(i, j) = v(i, j);
            if (!(std::abs(r(i, j)) <= 1.0 + tol)) return false;  // also NaN and Inf
        }
    // A margin of 1e-9 of the tolerance: rounding here and in numpy may differ in the last bits.
    return (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <= tol * (1.0 - 1e-9) &&
           r.determinant() > 0.0;
}

Out vector3_of(const Eigen::Vector3d& p) {
    Out out = new_array({3});
    for (int i = 0; i < 3; ++i) out.data()[i] = p[i];
    return out;
}

template <int Rows, int Cols, typename Matrix>
Out matrix_of(const Matrix& m) {
    Out out = new_array({Rows, Cols});
    Eigen::Map<Eigen::Matrix<double, Rows, Cols, Eigen::RowMajor>>(out.data()) = m;
    return out;
}

/// The IK of one pose from Python in one call: a closed-form solver (AnalyticIK, URIK or
/// RefinedIK, kept alive by this object) with the tolerances Robot.ik checks its inputs with
/// and the robot's controller joint mapping (sign, offset).
class SingleIK {
public:
    SingleIK(nb::object solver, double tol, double max_angle, const Joints& sign, const Joints& offset)
        : solver_(std::move(solver)), tol_(tol), max_angle_(max_angle) {
        if (!(bind<AnalyticIK>() || bind<URIK>() || bind<RefinedIK>()))
            throw nb::type_error("SingleIK: the solver must be an AnalyticIK, URIK or RefinedIK");
        for (int j = 0; j < kJoints; ++j) {
            sign_[j] = sign.view()(j);
            offset_[j] = offset.view()(j);
        }
    }

    /// (q (2, 8, 6) [rad]: the DH angles of the 8 branches and their controller angles
    /// sign * q + offset, status bits (8 bytes), reach code) of a checked pose: q is None unless
    /// reachable; None if an argument is not a plain float64 array that passes the checks.
    nb::object operator()(nb::handle position, nb::handle rotation, nb::handle reference) const {
        // The pose: position (3,) and rotation (3, 3), or a 4x4 transform as `rotation` with
        // position None (then its last row must be [0, 0, 0, 1] within 1e-12).
        Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
        Eigen::Matrix3d rot;
        if (position.is_none()) {
            Matrix4 t;
            if (!nb::try_cast(rotation, t, false)) return nb::none();
            const auto v = t.view();
            for (int i = 0; i < 3; ++i) {
                pose.translation()[i] = v(i, 3);
                if (!std::isfinite(v(i, 3)) || !(std::abs(v(3, i)) <= 1e-12)) return nb::none();
            }
            if (!(std::abs(v(3, 3) - 1.0) <= 1e-12)) return nb::none();
            if (!proper_rotation(v, tol_, rot)) return nb::none();
        } else {  // the parts of a Pose, checked when it was made
            Vector3 p;
            Matrix3 r;
            if (!nb::try_cast(position, p, false) || !nb::try_cast(rotation, r, false)) return nb::none();
            const auto pv = p.view();
            const auto rv = r.view();
            for (int i = 0; i < 3; ++i) {
                pose.translation()[i] = pv(i);
                for (int j = 0; j < 3; ++j) rot(i, j) = rv(i, j);
            }
        }
        pose.linear() = rot;
        Vector6d ref = Vector6d::Zero();
        if (!reference.is_none() && !read_joints(reference, max_angle_, ref)) return nb::none();
        IKSolutions sols;
        solve_(ik_, pose, ref, sols);
        if (sols.reach != Reach::kReachable) return nb::make_tuple(nb::none(), nb::none(), int(sols.reach));
        Out q = new_array({2, 8, kJoints});
        double* dh = q.data();
        double* controller = dh + 8 * kJoints;
        unsigned char flags[8];
        for (int b = 0; b < 8; ++b) {
            for (int j = 0; j < kJoints; ++j) {
                dh[kJoints * b + j] = sols.branch[b].q[j];
                controller[kJoints * b + j] = sign_[j] * sols.branch[b].q[j] + offset_[j];
            }
            flags[b] = sols.branch[b].status;
        }
        return nb::make_tuple(q, nb::bytes(flags, 8), 0);
    }

private:
    template <class Solver>
    bool bind() {
        const Solver* ik = nullptr;
        if (!nb::try_cast(solver_, ik) || ik == nullptr) return false;
        ik_ = ik;
        solve_ = [](const void* s, const Eigen::Isometry3d& t, const Vector6d& r, IKSolutions& out) {
            static_cast<const Solver*>(s)->solve(t, r, out);
        };
        return true;
    }

    nb::object solver_;
    const void* ik_ = nullptr;
    void (*solve_)(const void*, const Eigen::Isometry3d&, const Vector6d&, IKSolutions&) = nullptr;
    double tol_, max_angle_;
    Vector6d sign_, offset_;
};

}  // namespace

void bind_single_calls(nb::module_& m) {
    m.def(
        "fk_single",
        [](const DHChain& chain, nb::handle q, double max_angle) -> nb::object {
            Vector6d joints;
            if (!read_joints(q, max_angle, joints)) return nb::none();
            const Eigen::Isometry3d t = chain.tcp(joints);
            return nb::make_tuple(vector3_of(t.translation()), matrix_of<3, 3>(t.linear()));
        },
        "chain"_a, "q"_a.none(), "max_angle"_a,
        "(position (3,) [m], rotation (3, 3)) of the TCP for DH angles q, a float64 array (6,) of\n"
        "finite angles of magnitude <= max_angle [rad]; None for any other q.");
    m.def(
        "jacobian_single",
        [](const DHChain& chain, nb::handle q, double max_angle) -> nb::object {
            Vector6d joints;
            if (!read_joints(q, max_angle, joints)) return nb::none();
            return nb::cast(matrix_of<6, 6>(chain.jacobian(joints)));
        },
        "chain"_a, "q"_a.none(), "max_angle"_a,
        "The TCP Jacobian (6, 6) as DHChain.jacobian for q as in fk_single; None for any other q.");
    m.def(
        "pose_parts_are_proper",
        [](nb::handle position, nb::handle rotation, double tol) {
            Vector3 p;
            Matrix3 r;
            Eigen::Matrix3d rot;
            if (!nb::try_cast(position, p, false) || !nb::try_cast(rotation, r, false)) return false;
            const auto pv = p.view();
            for (int i = 0; i < 3; ++i)
                if (!std::isfinite(pv(i))) return false;
            return proper_rotation(r.view(), tol, rot);
        },
        "position"_a.none(), "rotation"_a.none(), "tol"_a,
        "True if position is a finite float64 array (3,) and rotation a float64 array (3, 3) that\n"
        "passes servoarm.kinematics.poses.check_rotation with the orthonormality tolerance tol.");
    nb::class_<SingleIK>(
        m, "SingleIK",
        "Robot.ik's call: SingleIK(solver, tol, max_angle, sign, offset)(position, rotation,\n"
        "reference) gives (q (2, 8, 6) [rad]: the 8 branches' DH angles and controller angles\n"
        "sign * q + offset, status bits (8 bytes), reach code) with q None if unreachable, checking the\n"
        "pose (position None and a 4x4 transform as rotation, or a Pose's position and rotation) and\n"
        "the reference as Robot.ik does (orthonormality tol, angles up to max_angle [rad]); None if\n"
        "an argument is not a plain float64 array that passes the checks.")
        .def(nb::init<nb::object, double, double, const Joints&, const Joints&>(), "solver"_a, "tol"_a, "max_angle"_a,
             "sign"_a, "offset"_a)
        .def("__call__", &SingleIK::operator(), "position"_a.none(), "rotation"_a.none(), "reference"_a.none());
}

}  // namespace servoarm
