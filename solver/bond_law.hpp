// Bond law: the contact bond of Potyondy & Cundall (2004) as the paper states it
// (physics.md §3): while intact, the linear springs also work in extension and there is
// no Coulomb slip; it breaks when the tensile elastic force -k_n delta or the elastic
// shear force |F_s,el| reaches the strength F_phi (material.cohesion). After a tensile
// break both forces vanish and the shear history is deleted; after a shear break the
// contact stays (Coulomb-capped) if the grains overlap. Elastic energy at the limit is
// F_phi^2 / (2 k_n).
#pragma once

#include "solver/contact_state.hpp"
#include "solver/vec3.hpp"

namespace saltus::solver {

struct BondLaw {
  double strength;  // F_phi (N)

  BondBreak test(double normal_elastic_force, const Vec3& shear_elastic) const {
    if (-normal_elastic_force >= strength) return BondBreak::kTension;
    if (norm2(shear_elastic) >= strength * strength) return BondBreak::kShear;
    return BondBreak::kNone;
  }
};

}  // namespace saltus::solver
