-- The paper's Table 1 from online runs, one row per (policy, seed); sparq_replay.report.paper averages over seeds.
-- Training-stream totals per run, defined as for a replay cell (every step, the executed branch), and the
-- run's last held-out evaluation.
WITH st AS (
    SELECT run_id, count(*) AS steps, count(DISTINCT episode) AS episodes,
           sum(CASE WHEN executed = 'oracle' THEN oracle_reward ELSE learner_reward END) AS total_reward,
           count(*) FILTER (WHERE queried) AS queries,
           count(*) FILTER (WHERE CASE WHEN executed = 'oracle' THEN oracle_success ELSE learner_success END) AS successes
    FROM steps GROUP BY run_id
), last_eval AS (
    SELECT run_id, arg_max(success_rate, step) AS success_rate, arg_max(final_dist_median, step) AS final_dist_median,
           arg_max(final_dist_mad, step) AS final_dist_mad
    FROM evals GROUP BY run_id
)
SELECT r.run_id, r.policy, r.seed, r.config.name AS campaign, to_json(r.config) AS config_json, st.steps, st.episodes, st.total_reward, st.queries, st.successes,
       last_eval.success_rate, last_eval.final_dist_median, last_eval.final_dist_mad,
       r.config.env.max_attempts AS max_attempts, r.config.learner.query_cost AS query_cost
FROM runs r JOIN st USING (run_id) JOIN last_eval USING (run_id)
WHERE r.status = 'complete'
ORDER BY r.policy, r.seed;
