"""The rule-based parser of free-form R2R / RxR English behind the ``rules`` instruction manager
(:mod:`evaltool.perception.instructions`): sentences -> clauses (:func:`split_clauses`), a clause ->
a :class:`~evaltool.perception.progress.SubGoal` (:func:`parse_clause`: motion verb, turn direction,
spatial relation, landmark labels and places). It never reads the benchmark's gold sub-instructions.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from evaltool.perception.progress import SubGoal

#: motion verbs (base forms); inflections are reduced by :func:`_verb`
VERBS = frozenset("""walk go turn head enter exit leave stop wait continue pass take make climb ascend descend
proceed move follow veer keep step cross approach face stand travel navigate come get reach circle curve bear
pause halt stay start begin find go look hang swing run jog loop round pivot advance""".split())
#: verbs that also name things (``tv stand``, ``the exit``): they do not end a noun phrase
_NOUN_VERBS = frozenset("stand exit turn step pass head face circle round cross stop run loop start".split())
#: verbs whose bare object may follow without a determiner (``facing sink``, ``exit bedroom``)
_TRANSITIVE = frozenset("face pass approach enter exit leave reach find cross climb ascend descend follow".split())
_IRREGULAR = {"went": "go", "goes": "go", "took": "take", "made": "make", "came": "come",
              "got": "get", "kept": "keep", "found": "find", "ran": "run", "stood": "stand"}
DETERMINERS = frozenset("the a an this that these those your another each".split())
DIRECTIONS = {"left": "left", "right": "right", "straight": "straight", "around": "around", "ahead": "straight",
              "forward": "straight", "forwards": "straight", "backward": "around", "backwards": "around"}
#: spatial relations, longest first (matched on whole words)
RELATIONS = ("in between", "in front of", "to the left of", "to the right of", "on the left of", "on the right of",
             "next to", "out of", "close to", "away from", "in the middle of", "at the end of", "to the end of",
             "in the vicinity of", "between", "amid", "amidst", "among", "amongst", "alongside", "past",
             "toward", "towards", "into", "through", "beside", "behind", "near", "by", "at", "around", "along",
             "across", "onto", "inside", "outside", "under", "over", "opposite", "beyond", "up", "down", "to", "in",
             "on", "from", "off", "until", "before", "after", "with", "of")
_REL_WORDS = frozenset(w for r in RELATIONS for w in r.split())
_CONJ = frozenset("and or but then so until while when once if as".split())
_PRONOUNS = frozenset("you it them it's its there here which who where what yourself".split())
#: auxiliaries and adverbs: they end a noun phrase and never start one
_FUNCTION_WORDS = frozenset("""is are was were be been being will would should can could has have had do does did
don't not just once all again also slightly completely very about almost then now only even immediately quickly
slowly carefully directly visible downstairs upstairs halfway outdoors indoors
upward upwards downward downwards for""".split())
#: adjectives dropped from the front of a label
ADJECTIVES = frozenset("""grey gray dark white black beige brown light red blue green yellow orange purple pink
wooden wood glass metal large big small little huge tiny tall short long wide narrow open closed first second
third fourth fifth next last other same far near nearest closest few couple main double single round square
large small brick marble tiled carpeted one two three four five six seven eight nine ten both several many some
few hard sharp slight quick immediate gentle old new modern antique more most less correct wrong""".split())
#: rooms: a noun phrase whose last word is one of these names a place, not an object
ROOMS = frozenset("""room kitchen bedroom bathroom hallway hall living dining family office closet laundry lounge
foyer lobby garage patio porch balcony basement attic den study corridor entryway landing library gym spa
nursery pantry washroom restroom toilets deck terrace courtyard yard garden area house building apartment
space loft theater theatre rooftop roof cellar""".split())
#: architectural structure (not queried as objects)
STRUCTURE = frozenset("""door doorway entrance exit opening threshold archway arch wall floor ceiling stairs
staircase stair steps stairway stairwell step corner window windows hallway passage passageway pathway walkway
entryway intersection""".split())
#: parts of something (``the top of the stairs``): the landmark is what follows ``of``
PARTS = frozenset("""top bottom end side front back middle edge corner foot base center centre head far flight set
vicinity circle row group line pair bunch stack cluster series collection number""".split())
#: nouns that are no landmark at all
NON_LANDMARKS = frozenset("""left right way direction turn time bit one ones distance feet foot meters metres
yards inches degrees spot point place position line path route lot level floor set pair stop gap""".split())
#: nouns ending in ``-ing``: not a participle (``the door leading out`` ends at ``door``, ``painting`` does not)
_ING_NOUNS = frozenset("""painting railing ceiling building landing opening drawing carpeting seating clothing lighting
molding moulding siding ring string wing railings paintings drawings""".split())
#: a noun phrase ending in these after another noun is one closed compound (``fire place`` -> ``fireplace``)
_CLOSED_HEADS = frozenset("way place".split())
#: a non-landmark head that names a thing after another noun (``drum set``)
_COMPOUND_HEADS = frozenset("set".split())
#: relations read as another (``amid`` the chairs is between them)
_RELATION_ALIASES = {"towards": "toward", "amid": "between", "amidst": "between", "among": "between",
                     "amongst": "between", "in the vicinity of": "near"}
#: ``can`` after these is a noun (``trash can``), not a modal
_CAN_NOUNS = frozenset("trash garbage waste rubbish recycling watering paint".split())
_TOKEN = re.compile(r"[a-z0-9]+(?:'[a-z]+)?|[.,;:!?]")
_NUMERAL = re.compile(r"\d+(?:st|nd|rd|th)?")
_SENTENCE = re.compile(r"[.!?;\n]+")


def _verb(word: str) -> str | None:
    """The base form of a motion verb (``walking`` -> ``walk``), or ``None``."""
    if word in _IRREGULAR:
        return _IRREGULAR[word]
    if word in VERBS:
        return word
    for suffix in ("ing", "ed", "es", "s"):
        if word.endswith(suffix) and len(word) >= len(suffix) + 2:
            stem = word[: -len(suffix)]
            for cand in (stem, stem + "e", stem[:-1] if len(stem) > 2 and stem[-1] == stem[-2] else stem):
                if cand in VERBS:
                    return cand
    return None


def singular(word: str) -> str:
    """A crude singular of an English noun (``couches`` -> ``couch``, ``stairs`` stays)."""
    if word in ("stairs", "glasses", "drawers") or len(word) < 4 or word.endswith(("ss", "us", "is")):
        return word
    if word.endswith("ies"):
        return word[:-3] + "y"
    if word.endswith(("ches", "shes", "sses", "xes")):
        return word[:-2]
    if word.endswith("ves") and word[:-3] in ("shel",):
        return word[:-3] + "f"
    if word.endswith("s"):
        return word[:-1]
    return word


def _is_numeral(word: str) -> bool:
    return _NUMERAL.fullmatch(word) is not None


def _is_adjective(word: str) -> bool:
    """A modifier dropped from the front of a label: a listed adjective, a number or an ordinal (``6th``)."""
    return word in ADJECTIVES or _is_numeral(word)


def _participle(word: str) -> bool:
    """``leading``, ``located``: an ``-ing`` / ``-ed`` form that is not a noun (``painting``, ``bed``)."""
    if len(word) > 4 and word.endswith("ing"):
        return word not in _ING_NOUNS
    return len(word) > 4 and word.endswith("ed") and not word.endswith("eed")


def _ends_phrase(word: str) -> bool:
    v = _verb(word)
    return (word in DETERMINERS or word in _REL_WORDS or word in _CONJ or word in _PRONOUNS or word in DIRECTIONS
            or word in _FUNCTION_WORDS or (v is not None and word not in _NOUN_VERBS)
            or not (word.isalpha() or _is_numeral(word)))


def _continues(tokens: list[str], j: int, words: list[str], after_determiner: bool) -> bool:
    """Whether ``tokens[j]`` extends the noun phrase ``words`` (the words read so far).

    Besides the words :func:`_ends_phrase` admits: a motion verb's form right after a determiner is
    a noun (``the bear``), an inflected one before a noun a modifier (``curved sofa``); ``can``
    after ``trash`` is a noun. A noun-verb followed by ``left`` / ``right`` or a determiner is the next
    verb (``the couches turn right``), so is a base form before a determiner or a relation (``an wait
    at``, ``and`` mistyped); after the head, an adjective (``the door nearest the stairs``) or a
    participle ending the phrase (``the doors leading out``) starts a post-modifier, not the noun.
    """
    t = tokens[j]
    nxt = tokens[j + 1] if j + 1 < len(tokens) else None
    modifiers_only = all(_is_adjective(w) or _participle(w) for w in words)
    if t == "can" and words and words[-1] in _CAN_NOUNS:
        return True
    if _is_numeral(t):
        return modifiers_only  # "the 6th seat", not "stop 18 inches"
    last = nxt is None or _ends_phrase(nxt)
    if words and not modifiers_only and last and (t in ADJECTIVES and t != "light" or _participle(t)):
        return False
    v = _verb(t)
    if v is None or t in _IRREGULAR:
        return not _ends_phrase(t)
    if t in _NOUN_VERBS:
        return nxt not in ("left", "right") and nxt not in DETERMINERS
    if not words and after_determiner and t == v:
        return nxt not in DETERMINERS and nxt not in _REL_WORDS and nxt not in DIRECTIONS
    if not words and not after_determiner and t.endswith("ing"):
        return False  # a gerund after a relation: "by heading downstairs", "after passing the bed"
    return t != v and modifiers_only and nxt is not None and not _ends_phrase(nxt) and _verb(nxt) is None


@dataclass(frozen=True)
class _Phrase:
    start: int  # the determiner, relation or verb before the words
    words: tuple[str, ...]
    end: int  # the token after the words


def _relative_pronoun(tokens: list[str], i: int) -> bool:
    """``that`` / ``which`` right after a noun opens a relative clause (``the doors that lead outside``)."""
    return tokens[i] in ("that", "which") and i > 0 and not _ends_phrase(tokens[i - 1])


def _phrase_start(tokens: list[str], i: int) -> bool:
    """A determiner, or a one-word relation or a transitive verb before a bare noun (``walk past wood
    table``, ``facing sink``)."""
    if tokens[i] in DETERMINERS:
        return not _relative_pronoun(tokens, i)
    bare = tokens[i] in _REL_WORDS or _verb(tokens[i]) in _TRANSITIVE
    return bare and i + 1 < len(tokens) and tokens[i + 1] not in DIRECTIONS and _continues(tokens, i + 1, [], False)


def _read_words(tokens: list[str], j: int, after_determiner: bool) -> list[str]:
    words: list[str] = []
    while j < len(tokens) and len(words) < 4 and _continues(tokens, j, words, after_determiner):
        words.append(tokens[j])
        j += 1
    return words


def _noun_phrases(tokens: list[str]) -> list[_Phrase]:
    """Noun phrases after a determiner, a one-word relation or a transitive verb, and their
    ``and`` / ``or`` coordinates. A phrase right before ``left`` / ``right`` (``an immediate right``)
    modifies the direction and is dropped; a relative clause's verb (``that lead``) is skipped."""
    out: list[_Phrase] = []
    i = 0
    while i < len(tokens):
        if _relative_pronoun(tokens, i):
            i += 2 if i + 1 < len(tokens) and not _ends_phrase(tokens[i + 1]) else 1
            continue
        if not _phrase_start(tokens, i):
            i += 1
            continue
        j = i + 1
        words = _read_words(tokens, j, tokens[i] in DETERMINERS)
        j += len(words)
        if words and _modifies_direction(tokens, j):
            words = []
        if words:
            out.append(_Phrase(i, tuple(words), j))
            # coordination without a determiner: "the table and chairs"
            while j + 1 < len(tokens) and tokens[j] in ("and", "or") and not _ends_phrase(tokens[j + 1]):
                more = _read_words(tokens, j + 1, False)
                if not more:
                    break
                out.append(_Phrase(j + 1, tuple(more), j + 1 + len(more)))
                j += 1 + len(more)
        i = max(j, i + 1)
    return out


def _modifies_direction(tokens: list[str], j: int) -> bool:
    """``left`` / ``right`` at ``j`` is the noun of the phrase before it (``make an immediate right and``),
    not the adverb of ``right next to`` / ``right there``."""
    if j >= len(tokens) or tokens[j] not in ("left", "right"):
        return False
    after = tokens[j + 1] if j + 1 < len(tokens) else None
    return after is None or (after not in _REL_WORDS and after not in ("there", "here"))


def _label(words: tuple[str, ...]) -> str:
    words = tuple(w for w in words if w != "'s")
    while len(words) > 1 and _is_adjective(words[0]):
        words = words[1:]
    if not words:
        return ""
    if len(words) > 1 and words[-1] in _CLOSED_HEADS and not _is_adjective(words[-2]) and not _participle(words[-2]):
        words = (*words[:-2], words[-2] + words[-1])  # "fire place", "door way"
    return " ".join((*words[:-1], singular(words[-1])))


def parse_clause(text: str) -> SubGoal:
    """One clause -> its verb, direction, relation, landmark labels and places."""
    tokens = _TOKEN.findall(text.lower())
    phrases = _noun_phrases(tokens)
    in_phrase = {k for ph in phrases for k in range(ph.end - len(ph.words), ph.end)}
    # the clause's verb is the first motion verb outside a noun phrase ("advance until the tv stand")
    verb = next((v for k, v in enumerate(map(_verb, tokens)) if v is not None and k not in in_phrase), None)
    direction = next((DIRECTIONS[t] for t in tokens if t in DIRECTIONS), None)
    landmarks: list[str] = []
    places: list[str] = []
    first_landmark_at = None
    for ph in phrases:
        if ph.words[-1] in PARTS and ph.end + 1 < len(tokens) and tokens[ph.end] == "of":
            continue  # "the top of the stairs", "a circle of chairs": the landmark is the next phrase
        label = _label(ph.words)
        if not label or all(_is_adjective(w) or _participle(w) for w in label.split()):
            continue
        head = label.split()[-1]
        compound = head in _COMPOUND_HEADS and " " in label  # "drum set"
        if (head in NON_LANDMARKS and not compound) or label in DIRECTIONS or label in PARTS:
            continue
        if head in ROOMS or head in STRUCTURE or singular(head) in STRUCTURE:
            if label not in places:
                places.append(label)
            continue
        if label not in landmarks:
            landmarks.append(label)
        if first_landmark_at is None:
            first_landmark_at = ph.start
    relation = _relation(tokens, first_landmark_at)
    return SubGoal(text=text.strip(), landmarks=tuple(landmarks), verb=verb, relation=relation,
                   direction=direction, places=tuple(places))


_BY_FIRST: dict[str, list[tuple[str, ...]]] = {}
for _rel in RELATIONS:
    _BY_FIRST.setdefault(_rel.split()[0], []).append(tuple(_rel.split()))


def _relation(tokens: list[str], before: int | None) -> str | None:
    """The relation ending latest before the first landmark, the longest of those (else the first
    relation of the clause); ``towards`` reads ``toward``, ``amid`` / ``among`` read ``between``."""
    found = []  # (start, end, words)
    for i, t in enumerate(tokens):
        for rel in _BY_FIRST.get(t, ()):
            if tuple(tokens[i:i + len(rel)]) == rel:
                found.append((i, i + len(rel), rel))
    if not found:
        return None
    prior = [f for f in found if before is not None and f[0] < before]
    if prior:
        best = max(prior, key=lambda f: (f[1], f[1] - f[0]))
    else:
        best = min(found, key=lambda f: (f[0], -(f[1] - f[0])))
    rel = " ".join(best[2])
    return _RELATION_ALIASES.get(rel, rel)


def split_clauses(text: str) -> list[str]:
    """Sentences, then clauses at ``then`` / ``after that`` and at ``and`` / ``,`` before a verb."""
    return [c for _, c in sentence_clauses(text)]


def sentence_clauses(text: str) -> list[tuple[int, str]]:
    """(sentence index, clause) pairs of :func:`split_clauses`."""
    out: list[tuple[int, str]] = []
    for n, sentence in enumerate(_SENTENCE.split(text)):
        part: list[str] = []
        _split_sentence(sentence, part)
        out += [(n, c) for c in part]
    return out


def _split_sentence(sentence: str, out: list[str]) -> None:
    """Append the clauses of one sentence to ``out``."""
    words = sentence.replace(",", " , ").split()
    cur: list[str] = []
    i = 0
    while i < len(words):
        w = words[i].lower()
        two = f"{w} {words[i + 1].lower()}" if i + 1 < len(words) else ""
        if two in ("after that", "and then") or w in ("then", "afterwards"):
            _flush(cur, out)
            cur = []
            i += 2 if two in ("after that", "and then") else 1
            continue
        if w in ("and", ",") and i + 1 < len(words):
            k = i + 1
            while k < len(words) and words[k].lower() in ("and", ",", "now", "just", "immediately", "slowly"):
                k += 1
            nxt = words[k].lower().strip(".,") if k < len(words) else ""
            if _verb(nxt) is not None and nxt != "look":
                _flush(cur, out)
                cur = []
                i = k
                continue
        cur.append(words[i])
        i += 1
    _flush(cur, out)


def _flush(words: list[str], out: list[str]) -> None:
    text = " ".join(words).replace(" ,", ",").strip(" ,")
    if re.search(r"[a-zA-Z]", text):
        out.append(text)
