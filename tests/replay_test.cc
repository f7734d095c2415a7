#include "lesson/rl/replay.h"

#include <gtest/gtest.h>

#include <set>

namespace lesson::rl {
namespace {

// obs[t] = (episode id, t); ag[t] = 10 * t; goal[t] = -t; action[t] = t.
Episode tagged_episode(const EpisodeLayout& l, int id) {
  Episode e;
  e.resize(l);
  for (int t = 0; t <= l.T; ++t) {
    e.obs[t * 2] = static_cast<float>(id);
    e.obs[t * 2 + 1] = static_cast<float>(t);
    e.ag[t] = 10.f * t;
    if (t < l.T) {
      e.goal[t] = -static_cast<float>(t);
      e.action[t] = static_cast<float>(t);
    }
  }
  return e;
}

const EpisodeLayout kLayout{20, 2, 1, 1, 0};

TEST(EpisodeReplay, TripletsComeFromOneEpisodeWithinReach) {
  EpisodeReplay replay(10, kLayout);
  for (int id = 0; id < 4; ++id) replay.store(tagged_episode(kLayout, id));
  Rng rng(1);
  EpisodeReplay::TripletBatch b;
  std::set<int> anchors;
  const int c = 5;
  for (int round = 0; round < 50; ++round) {
    replay.sample_triplets(100, c, rng, b);
    for (int i = 0; i < 100; ++i) {
      const float ep = b.anchor[2 * i], t = b.anchor[2 * i + 1];
      ASSERT_EQ(b.positive[2 * i], ep);
      ASSERT_EQ(b.negative[2 * i], ep);
      ASSERT_EQ(b.positive[2 * i + 1], t + 1);
      ASSERT_EQ(b.negative[2 * i + 1], t + c);
      ASSERT_LT(t + c, kLayout.T);
      anchors.insert(static_cast<int>(t));
    }
  }
  EXPECT_EQ(anchors.size(), static_cast<size_t>(kLayout.T - c));  // every t in [0, T - c)
}

TEST(EpisodeReplay, TransitionsPairStepsOfTheSameEpisode) {
  EpisodeReplay replay(10, kLayout);
  for (int id = 0; id < 3; ++id) replay.store(tagged_episode(kLayout, id));
  Rng rng(2);
  EpisodeReplay::TransitionBatch b;
  std::set<int> steps;
  for (int round = 0; round < 20; ++round) {
    replay.sample_transitions(128, rng, b);
    for (int i = 0; i < 128; ++i) {
      const float ep = b.obs[2 * i], t = b.obs[2 * i + 1];
      ASSERT_EQ(b.next_obs[2 * i], ep);
      ASSERT_EQ(b.next_obs[2 * i + 1], t + 1);
      ASSERT_EQ(b.next_ag[i], 10.f * (t + 1));
      ASSERT_EQ(b.goal[i], -t);
      ASSERT_EQ(b.action[i], t);
      steps.insert(static_cast<int>(t));
    }
  }
  EXPECT_EQ(steps.size(), static_cast<size_t>(kLayout.T));  // t in [0, T)
}

TEST(EpisodeReplay, EvictsTheOldestEpisodeFirst) {
  EpisodeReplay replay(3, kLayout);
  for (int id = 0; id < 5; ++id) replay.store(tagged_episode(kLayout, id));
  EXPECT_EQ(replay.size(), 3);
  EXPECT_EQ(replay.position(), 2);  // episode 5 would overwrite slot 2 (episode 2)
  std::set<int> ids;
  for (int slot = 0; slot < 3; ++slot) ids.insert(static_cast<int>(replay.obs(slot, 0)[0]));
  EXPECT_EQ(ids, (std::set<int>{2, 3, 4}));
  EXPECT_EQ(replay.obs(0, 0)[0], 3.f);  // slot 0 now holds episode 3
}

// The newest rows, oldest first, before and after the ring wraps; all of them when fewer.
TEST(TransitionReplay, RecentIsTheNewestRowsOldestFirst) {
  TransitionReplay replay(5, 1, 1);
  TransitionReplay::Batch b;
  auto push = [&](int i) {
    const float v = static_cast<float>(i);
    replay.push(std::vector<float>{v}, std::vector<float>{-v}, v, std::vector<float>{v + 1}, 1.f);
  };
  for (int i = 0; i < 2; ++i) push(i);
  replay.recent(3, b);
  EXPECT_EQ(b.obs, (std::vector<float>{0, 1}));
  for (int i = 2; i < 7; ++i) push(i);  // 7 pushes into 5 rows: 0 and 1 are gone
  replay.recent(3, b);
  EXPECT_EQ(b.obs, (std::vector<float>{4, 5, 6}));
  EXPECT_EQ(b.action, (std::vector<float>{-4, -5, -6}));
  EXPECT_EQ(b.next_obs, (std::vector<float>{5, 6, 7}));
  replay.recent(9, b);
  EXPECT_EQ(b.obs, (std::vector<float>{2, 3, 4, 5, 6}));
}

TEST(TransitionReplay, SamplesDistinctRowsAndWrapsAround) {
  TransitionReplay replay(200, 1, 1);
  for (int i = 0; i < 250; ++i) {
    const float v = static_cast<float>(i);
    replay.push(std::vector<float>{v}, std::vector<float>{v}, v, std::vector<float>{v + 1}, 1.f);
  }
  EXPECT_EQ(replay.size(), 200);
  Rng rng(3);
  TransitionReplay::Batch b;
  for (int round = 0; round < 20; ++round) {
    replay.sample(128, rng, b);
    std::set<float> seen(b.obs.begin(), b.obs.end());
    ASSERT_EQ(seen.size(), 128u);  // without replacement
    for (int i = 0; i < 128; ++i) {
      ASSERT_GE(b.obs[i], 50.f);  // the first 50 were overwritten
      ASSERT_EQ(b.next_obs[i], b.obs[i] + 1);
      ASSERT_EQ(b.reward[i], b.obs[i]);
    }
  }
}

// Floyd's order is a uniform set but not a uniform order: while the ring holds few rows more than
// the batch, its collisions append consecutive rows at consecutive positions. kShuffled keeps the
// set and makes each position independent of its neighbour.
TEST(RowRing, ShuffledOrderPairsNeighboursOnlyByChance) {
  RowRing ring(150, 1);
  for (int i = 0; i < 150; ++i) *ring.push() = static_cast<float>(i);
  auto adjacent_share = [&](SampleOrder order) {
    Rng rng(5);
    std::vector<int> picked;
    int adjacent = 0, pairs = 0;
    for (int round = 0; round < 200; ++round) {
      ring.sample(100, rng, picked, order);
      EXPECT_EQ(std::set<int>(picked.begin(), picked.end()).size(), 100u);
      for (size_t i = 1; i < picked.size(); ++i, ++pairs) adjacent += picked[i] == picked[i - 1] + 1;
    }
    return static_cast<double>(adjacent) / pairs;
  };
  EXPECT_GT(adjacent_share(SampleOrder::kFloyd), 0.15);    // about 0.24
  EXPECT_LT(adjacent_share(SampleOrder::kShuffled), 0.02);  // 1/150 by chance
}

}  // namespace
}  // namespace lesson::rl
