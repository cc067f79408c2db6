; The oracle's model of the cpartnr skills (semantics.md, "Agents and skills").
;
; Two agents with capabilities: both navigate, pick, place, open and close; only an agent
; with (state-skills ?a) (the human) cleans, fills, pours and powers objects on or off.
; Costs are the simulator's step durations: Navigate is the static (nav-cost ?from ?to)
; the compiler fills in from the scene geometry; Pick/Place 2, Open/Close 3,
; Clean/Fill/Pour/PowerOff 2, PowerOn 3. Plans minimize total-cost.
;
; Locations are furniture (rooms' floors included) and the agents' start points.
; One object per gripper. A closed articulated furniture blocks Pick within, not Place within
; (the original's oracle Place never checks it; the simulator's place_checks_open is off);
; (accessible ?f) holds for every furniture that is not closed. A recorded next-to pair
; ends when either object is picked, so (next-to ?a ?b) holds exactly while both stay on
; one furniture (the reference of a next-to placement is on or inside that furniture).
; Next-to placements are only made for the pairs some goal asks about, (next-to-goal ?o ?r):
; no other pair is ever read, and grounding every pair would dominate the translation.
; A state skill needs the object within reach: held, or on the furniture the agent is at.
; Objects whose type needs water to be cleaned are (cleanable ?o) only; the others are
; also (dry-cleanable ?o).

(define (domain cpartnr)
  (:requirements :strips :typing :negative-preconditions :disjunctive-preconditions
                 :conditional-effects :numeric-fluents :action-costs)

  (:types
    agent item location - object
    furniture start - location)

  (:predicates
    (at ?a - agent ?l - location)
    (hand-empty ?a - agent)
    (holding ?a - agent ?o - item)
    (on ?o - item ?f - furniture)
    (inside ?o - item ?f - furniture)
    (next-to ?o - item ?p - item)
    (next-to-goal ?o - item ?p - item)
    (supports-on ?f - furniture)
    (supports-within ?f - furniture)
    (articulated ?f - furniture)
    (closed ?f - furniture)
    (accessible ?f - furniture)
    (has-faucet ?f - furniture)
    (state-skills ?a - agent)
    (cleanable ?o - item)
    (dry-cleanable ?o - item)
    (fillable ?o - item)
    (powerable ?o - item)
    (clean ?o - item)
    (dirty ?o - item)
    (filled ?o - item)
    (empty ?o - item)
    (powered-on ?o - item)
    (powered-off ?o - item))

  (:functions
    (nav-cost ?from - location ?to - furniture) - number
    (total-cost) - number)

  ; --- moving ------------------------------------------------------------------------

  (:action navigate
    :parameters (?a - agent ?from - location ?to - furniture)
    :precondition (at ?a ?from)
    :effect (and (not (at ?a ?from)) (at ?a ?to)
                 (increase (total-cost) (nav-cost ?from ?to))))

  (:action pick
    :parameters (?a - agent ?o - item ?f - furniture)
    :precondition (and (at ?a ?f) (hand-empty ?a) (on ?o ?f))
    :effect (and (not (on ?o ?f)) (not (hand-empty ?a)) (holding ?a ?o)
                 (forall (?x - item) (and (not (next-to ?o ?x)) (not (next-to ?x ?o))))
                 (increase (total-cost) 2)))

  (:action pick-within
    :parameters (?a - agent ?o - item ?f - furniture)
    :precondition (and (at ?a ?f) (hand-empty ?a) (inside ?o ?f) (accessible ?f))
    :effect (and (not (inside ?o ?f)) (not (hand-empty ?a)) (holding ?a ?o)
                 (forall (?x - item) (and (not (next-to ?o ?x)) (not (next-to ?x ?o))))
                 (increase (total-cost) 2)))

  (:action place-on
    :parameters (?a - agent ?o - item ?f - furniture)
    :precondition (and (at ?a ?f) (holding ?a ?o) (supports-on ?f))
    :effect (and (on ?o ?f) (hand-empty ?a) (not (holding ?a ?o))
                 (increase (total-cost) 2)))

  (:action place-within
    :parameters (?a - agent ?o - item ?f - furniture)
    :precondition (and (at ?a ?f) (holding ?a ?o) (supports-within ?f))
    :effect (and (inside ?o ?f) (hand-empty ?a) (not (holding ?a ?o))
                 (increase (total-cost) 2)))

  (:action place-next-to
    :parameters (?a - agent ?o - item ?f - furniture ?r - item)
    :precondition (and (at ?a ?f) (holding ?a ?o) (supports-on ?f) (next-to-goal ?o ?r)
                       (or (on ?r ?f) (inside ?r ?f)))
    :effect (and (on ?o ?f) (hand-empty ?a) (not (holding ?a ?o))
                 (next-to ?o ?r) (next-to ?r ?o)
                 (increase (total-cost) 2)))

  (:action place-within-next-to
    :parameters (?a - agent ?o - item ?f - furniture ?r - item)
    :precondition (and (at ?a ?f) (holding ?a ?o) (supports-within ?f)
                       (next-to-goal ?o ?r) (or (on ?r ?f) (inside ?r ?f)))
    :effect (and (inside ?o ?f) (hand-empty ?a) (not (holding ?a ?o))
                 (next-to ?o ?r) (next-to ?r ?o)
                 (increase (total-cost) 2)))

  ; --- articulated furniture ---------------------------------------------------------

  (:action open
    :parameters (?a - agent ?f - furniture)
    :precondition (and (at ?a ?f) (articulated ?f) (closed ?f))
    :effect (and (not (closed ?f)) (accessible ?f) (increase (total-cost) 3)))

  (:action close
    :parameters (?a - agent ?f - furniture)
    :precondition (and (at ?a ?f) (articulated ?f) (accessible ?f))
    :effect (and (closed ?f) (not (accessible ?f)) (increase (total-cost) 3)))

  ; --- object states (state-skills only) ---------------------------------------------

  (:action clean-held
    :parameters (?a - agent ?o - item)
    :precondition (and (state-skills ?a) (holding ?a ?o) (dry-cleanable ?o))
    :effect (and (clean ?o) (not (dirty ?o)) (increase (total-cost) 2)))

  (:action clean-on
    :parameters (?a - agent ?o - item ?f - furniture)
    :precondition (and (state-skills ?a) (at ?a ?f) (on ?o ?f) (dry-cleanable ?o))
    :effect (and (clean ?o) (not (dirty ?o)) (increase (total-cost) 2)))

  (:action clean-held-at-faucet
    :parameters (?a - agent ?o - item ?f - furniture)
    :precondition (and (state-skills ?a) (holding ?a ?o) (at ?a ?f) (has-faucet ?f)
                       (cleanable ?o))
    :effect (and (clean ?o) (not (dirty ?o)) (increase (total-cost) 2)))

  (:action clean-on-at-faucet
    :parameters (?a - agent ?o - item ?f - furniture)
    :precondition (and (state-skills ?a) (at ?a ?f) (on ?o ?f) (has-faucet ?f)
                       (cleanable ?o))
    :effect (and (clean ?o) (not (dirty ?o)) (increase (total-cost) 2)))

  (:action fill-held
    :parameters (?a - agent ?o - item ?f - furniture)
    :precondition (and (state-skills ?a) (holding ?a ?o) (at ?a ?f) (has-faucet ?f)
                       (fillable ?o))
    :effect (and (filled ?o) (not (empty ?o)) (increase (total-cost) 2)))

  (:action fill-on
    :parameters (?a - agent ?o - item ?f - furniture)
    :precondition (and (state-skills ?a) (at ?a ?f) (on ?o ?f) (has-faucet ?f)
                       (fillable ?o))
    :effect (and (filled ?o) (not (empty ?o)) (increase (total-cost) 2)))

  (:action pour
    :parameters (?a - agent ?s - item ?t - item ?f - furniture)
    :precondition (and (state-skills ?a) (holding ?a ?s) (filled ?s) (at ?a ?f) (on ?t ?f)
                       (fillable ?t))
    :effect (and (filled ?t) (not (empty ?t)) (increase (total-cost) 2)))

  (:action power-on-held
    :parameters (?a - agent ?o - item)
    :precondition (and (state-skills ?a) (holding ?a ?o) (powerable ?o))
    :effect (and (powered-on ?o) (not (powered-off ?o)) (increase (total-cost) 3)))

  (:action power-on
    :parameters (?a - agent ?o - item ?f - furniture)
    :precondition (and (state-skills ?a) (at ?a ?f) (on ?o ?f) (powerable ?o))
    :effect (and (powered-on ?o) (not (powered-off ?o)) (increase (total-cost) 3)))

  (:action power-off-held
    :parameters (?a - agent ?o - item)
    :precondition (and (state-skills ?a) (holding ?a ?o) (powerable ?o))
    :effect (and (powered-off ?o) (not (powered-on ?o)) (increase (total-cost) 2)))

  (:action power-off
    :parameters (?a - agent ?o - item ?f - furniture)
    :precondition (and (state-skills ?a) (at ?a ?f) (on ?o ?f) (powerable ?o))
    :effect (and (powered-off ?o) (not (powered-on ?o)) (increase (total-cost) 2)))
)
