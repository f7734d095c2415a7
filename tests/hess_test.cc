// HESS's exploration parts (subgoal/hess.h) against values computed by hand from the reference
// code's rules (docs/notes/hess-reference.md).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "lesson/io/archive.h"
#include "lesson/subgoal/hess.h"

namespace lesson::subgoal::hess {
namespace {

using V = std::vector<float>;

TEST(Hess, GridCountsCellsOfThreeFlooringTowardsMinusInfinity) {
  GridTable visits;  // cell 3.0
  visits.add(V{0.f, 0.f});
  visits.add(V{2.9f, 2.9f});    // same cell (0, 0)
  visits.add(V{3.0f, 0.f});     // (1, 0)
  visits.add(V{-0.1f, 0.f});    // (-1, 0): floor, not truncation
  visits.add(V{-3.0f, -3.1f});  // (-1, -2)
  EXPECT_EQ(visits.get(V{1.5f, 1.5f}), 2);
  EXPECT_EQ(visits.get(V{5.9f, 2.f}), 1);
  EXPECT_EQ(visits.get(V{-2.f, 1.f}), 1);
  EXPECT_EQ(visits.get(V{-0.5f, -5.9f}), 1);
  EXPECT_EQ(visits.get(V{100.f, 100.f}), 0);  // never visited
  EXPECT_EQ(visits.cells().size(), 4u);
}

TEST(Hess, CountProbabilityIsASigmoidOfTenTimesTheSuccessRate) {
  EXPECT_NEAR(count_probability(0.0), 0.7311, 1e-4);
  EXPECT_NEAR(count_probability(0.05), 0.5, 1e-12);
  EXPECT_NEAR(count_probability(0.1), 0.2689, 1e-4);
  EXPECT_NEAR(count_probability(0.2), 0.0474, 1e-4);
  EXPECT_NEAR(count_probability(0.5), 1.234e-4, 1e-6);
}

TEST(Hess, FutureCountsDiscountTheVisitsAheadWithTheLastWriterQuirk) {
  GridTable visits;
  visits.add(V{1, 1}, 4);   // cell (0, 0): 4 visits
  visits.add(V{4, 1}, 2);   // cell (1, 0): 2
  // One episode, H = 2 boundary states: (0,0) then (1,0). N_1 = 2, N_0 = 4 + 0.5 * 2 = 5.
  const GridTable one = future_counts({{V{1, 1}, V{4, 1}}}, visits, 0.5);
  EXPECT_DOUBLE_EQ(one.get(V{1, 1}), (5 + 1) / 2.0);
  EXPECT_DOUBLE_EQ(one.get(V{4, 1}), (2 + 1) / 2.0);
  EXPECT_EQ(one.get(V{40, 40}), 1);  // no boundary state there: (0 + 1) / (0 + 1), as the reference's table
  // Two episodes in cell (0, 0): N = 5 (first) and N = 4 + 0.5 * 0 = 4 (second, H = 1). The
  // reference's += keeps the last writer's N: (4 + 1) / (2 + 1); summed: (9 + 1) / 3.
  const std::vector<std::vector<V>> two = {{V{1, 1}, V{4, 1}}, {V{2, 2}}};
  EXPECT_DOUBLE_EQ(future_counts(two, visits, 0.5).get(V{1, 1}), 5.0 / 3);
  EXPECT_DOUBLE_EQ(future_counts(two, visits, 0.5, /*last_writer=*/false).get(V{1, 1}), 10.0 / 3);
}

TEST(Hess, TheSubgoalIsTheLeastCountedCandidateWithinTheRadius) {
  const V phi_s{0, 0};
  const std::vector<V> candidates = {V{30, 0}, V{4, 4}, V{10, 1}, V{0, 0}, V{-5, 6}};
  GridTable future(3.0, 1.0), potential;
  future.set(V{4, 4}, 3.0);    // cell (1, 1)
  future.set(V{10, 1}, 2.0);   // cell (3, 0)
  future.set(V{-5, 6}, 2.5);   // cell (-2, 2)
  future.set(V{30, 0}, 0.0);   // the lowest, but 30 away: out of the radius
  potential.set(V{10, 1}, 1.0);
  // Episode 300: no potential, no push; (0, 0) is at distance 0 and excluded.
  Selection s = select_subgoal(phi_s, candidates, future, potential, 300);
  EXPECT_TRUE(s.in_radius);
  EXPECT_EQ(s.index, 2u);
  EXPECT_EQ(s.subgoal, (V{10, 1}));
  // Episode 401: 10 x potential makes (10, 1) score 12; (-5, 6) wins with 2.5, pushed 5 further out.
  s = select_subgoal(phi_s, candidates, future, potential, 401);
  EXPECT_EQ(s.index, 4u);
  EXPECT_EQ(s.unpushed, (V{-5, 6}));
  const double norm = std::sqrt(25.0 + 36.0);
  EXPECT_NEAR(s.subgoal[0], -5 - 5 * 5 / norm, 1e-5);
  EXPECT_NEAR(s.subgoal[1], 6 + 5 * 6 / norm, 1e-5);
  // None within the radius: the first candidate, as the reference falls back.
  s = select_subgoal(phi_s, {V{50, 0}, V{0, 60}}, future, potential, 300);
  EXPECT_FALSE(s.in_radius);
  EXPECT_EQ(s.index, 0u);
}

TEST(Hess, TablesResumeAsSaved) {
  GridTable t;
  t.add(V{-7, 2}, 1.5);
  t.add(V{100, -3}, 4);
  io::Archive ar;
  {
    rl::StateIo io = rl::StateIo::saving(ar);
    t.state(io, "hess.visits");
  }
  GridTable back;
  rl::StateIo in = rl::StateIo::loading(ar);
  back.state(in, "hess.visits");
  EXPECT_EQ(back.cells(), t.cells());
}

}  // namespace
}  // namespace lesson::subgoal::hess

namespace lesson::subgoal::hess {
namespace {

TEST(Hess, StableLossAndItsScheduleByHand) {
  // Two states, two dims: phi - phi_old = (1, -2), (0, 3): (1 + 4 + 0 + 9) / 4 = 3.5.
  EXPECT_DOUBLE_EQ(stable_loss(V{1, 0, 2, 3}, V{0, 2, 2, 0}), 3.5);
  EXPECT_THROW(stable_loss(V{1, 2}, V{1}), std::invalid_argument);
  HessConfig c;
  EXPECT_EQ(stable_coefficient(100, c), 0.0);   // the first round: off
  EXPECT_EQ(stable_coefficient(200, c), 0.001);
  EXPECT_EQ(stable_coefficient(500, c), 0.001);  // strictly after 500
  EXPECT_EQ(stable_coefficient(600, c), 0.1);
  HessConfig images;
  images.stable_after = 1000;  // the reference's image runs
  EXPECT_EQ(stable_coefficient(1000, images), 0.001);
  EXPECT_EQ(stable_coefficient(1100, images), 0.1);
  c.stable = false;
  EXPECT_EQ(stable_coefficient(600, c), 0.0);
}

TEST(Hess, RoundPositionsTakeTheHighLossHalfAndAllButTheLowestThirtyPercent) {
  const V p{0.9f, 0.1f, 0.5f, 0.3f, 0.7f, 0.2f, 0.8f, 0.4f, 0.6f, 1.0f};
  const RoundPositions r = round_positions(p);
  // Ascending by loss: 1(0.1) 5(0.2) 3(0.3) 7(0.4) 2(0.5) 8(0.6) 4(0.7) 6(0.8) 0(0.9) 9(1.0).
  EXPECT_EQ(r.triplets, (std::vector<size_t>{8, 4, 6, 0, 9}));
  EXPECT_EQ(r.stable, (std::vector<size_t>{7, 2, 8, 4, 6, 0, 9}));
  const RoundPositions ties = round_positions(V{1, 1, 1, 1});  // a stable sort keeps the order
  EXPECT_EQ(ties.triplets, (std::vector<size_t>{2, 3}));
  EXPECT_EQ(ties.stable, (std::vector<size_t>{1, 2, 3}));
}

}  // namespace
}  // namespace lesson::subgoal::hess
