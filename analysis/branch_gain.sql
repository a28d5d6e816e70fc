-- The counterfactual gain of asking, per run and per tenth of training:
-- how much better the oracle's branch did than the learner's, in reward and in success.
WITH s AS (
    SELECT *, ntile(10) OVER (PARTITION BY run_id ORDER BY step) AS decile FROM steps WHERE NOT oracle_abstained
)
SELECT run_id, policy, seed, decile,
       avg(oracle_reward - learner_reward)             AS reward_gain,
       avg(oracle_success::INT - learner_success::INT) AS success_gain,
       count(*) FILTER (WHERE queried)                 AS queries
FROM s
GROUP BY run_id, policy, seed, decile
ORDER BY run_id, decile;
