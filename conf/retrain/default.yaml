# Scheduled re-training (`bigrasp serve --cron "0 3 * * *"`): retrain when the data fingerprint
# changed (or force), register the candidate, move the `champion` alias only when it is not worse.
force: false
metric: test/bcacr            # the deciding test metric, higher is better
higher_is_better: true
tolerance: 0.0                # promote when candidate >= champion - tolerance (< 0: demand a margin)
secondary: test/balance_ok_rate   # breaks exact ties on the metric
experiment: bigrasp-retrain
reevaluate_champion: true     # score the champion on the same fixed test split as the candidate (an error if it cannot be); false: compare with the metrics its run recorded
